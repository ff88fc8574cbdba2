"""``cornerpoint3d study run|list|report|status``: carry out an experiment spec and report it.

::

    cornerpoint3d study run SPEC --out DIR [--checkpoints DIR | --no-shipped] [--no-train] [--jobs N] [--root NAME=PATH]
                            [--executor local|slurm] [--slurm-partition P] [--slurm-time MIN] [--slurm-cpus N] ...
    cornerpoint3d study list SPEC --out DIR [--root NAME=PATH]   # one self-contained command per missing step
    cornerpoint3d study generate SPEC [--domain NAME ...] [--split train|val] [--root NAME=PATH]   # its sim domains
    cornerpoint3d study report DIR --out REPORT_DIR [--spec SPEC] [--readme FILE ...] [--partial] [--jobs N]
                               [--root NAME=PATH]
    cornerpoint3d study status DIR [--spec SPEC] [--json] [--checkpoints DIR | --no-shipped] [--root NAME=PATH]
    cornerpoint3d study manifest SPEC [--study DIR] [--checkpoints DIR] [--root NAME=PATH]   # DIR/MANIFEST.json
    cornerpoint3d study publish SPEC --study DIR --tables PATTERN... [--checkpoints DIR] [--tolerance AP] [--jobs N]
                                [--finished] [--root NAME=PATH]

``run`` generates missing simulated domains, trains the runs without a checkpoint (a finished
run in DIR or a matching release checkpoint is reused; a killed run resumes with the same
command) and tests every run the tables need; with ``--executor slurm`` each training and test
is a SLURM job instead (``study.slurm``), submitted after the jobs it needs. ``report`` writes
``report.md``, ``report.json``, a CSV per table, the G_cs pictures and ``index.html``.
``status`` says how far a study folder is, while ``study run`` works in it or after
(``study.status``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Optional

from cornerpoint3d.commands.arg_types import int_at_least, positive_int
from cornerpoint3d.commands.train import processes_arg
from cornerpoint3d.errors import InputError
from cornerpoint3d.sim.generate import SPLITS
from cornerpoint3d.study.slurm import DEFAULT_CPUS, DEFAULT_MINUTES, SlurmFlags


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="study_command", metavar="ACTION", required=True)
    run = sub.add_parser("run", help="train what is missing, test every run of the tables")
    run.add_argument("spec", help="study YAML (configs/studies/)")
    run.add_argument("--out", required=True, help="study folder (runs/, tests/, study.json)")
    run.add_argument("--no-train", action="store_true", help="refuse to train: every run needs a checkpoint")
    run.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto", help="where training runs")
    run.add_argument("--processes", type=processes_arg, default="auto",
                     help="CPU training processes per run (as `train --processes`)")
    run.add_argument("--threads", type=positive_int, default=None, help="torch CPU threads per process")
    run.add_argument("--jobs", type=positive_int, default=1,
                     help="steps (trainings, tests) run side by side, each in its own process with its "
                          "share of the cores and its output in DIR/logs/ (default 1: one after the other, "
                          "here; on a CPU, 2 jobs of one process each train sooner than 1 job of 2)")
    run.add_argument("--executor", choices=["local", "slurm"], default="local",
                     help="local: the steps run here (default); slurm: each training and test is submitted "
                          "as a SLURM job (through submitit, pip install 'cornerpoint3d[cluster]'), a second "
                          "stage after its first stage, a test after its run; submitit's files in DIR/slurm/")
    run.add_argument("--slurm-partition", default=None, metavar="NAME",
                     help="SLURM partition of the jobs, over the spec's resources (default: the cluster's)")
    run.add_argument("--slurm-time", type=positive_int, default=None, metavar="MINUTES",
                     help=f"time limit of each job, minutes, over the spec's resources (default {DEFAULT_MINUTES}); "
                          "a training cut there is requeued and resumes")
    run.add_argument("--slurm-cpus", type=positive_int, default=None, metavar="N",
                     help=f"CPUs of each job, over the spec's resources (default {DEFAULT_CPUS})")
    run.add_argument("--slurm-gpus", type=int_at_least(0), default=None, metavar="N",
                     help="GPUs of each job, over the spec's resources (default 0; --device cuda needs at least 1 "
                          "for each training)")
    run.add_argument("--slurm-mem", type=positive_int, default=None, metavar="GIB",
                     help="memory of each job, GiB, over the spec's resources (default: the partition's)")
    lst = sub.add_parser("list", help="print one command per missing step (for a cluster scheduler), the report last")
    lst.add_argument("spec")
    lst.add_argument("--out", required=True, help="study folder the commands write into")
    gen = sub.add_parser("generate", help="generate (or resume) the spec's simulated domains, as `study run` does")
    gen.add_argument("spec")
    gen.add_argument("--domain", action="append", default=None, metavar="NAME",
                     help="only this domain of the spec (repeatable; default: every simulated domain)")
    gen.add_argument("--split", action="append", choices=SPLITS, default=None,
                     help="only the frames of this split (repeatable; default both)")
    rep = sub.add_parser("report", help="tables (Markdown, CSV, JSON) and an HTML page of a study folder")
    rep.add_argument("folder", help="study folder written by `study run`")
    rep.add_argument("--out", required=True, help="report folder")
    rep.add_argument("--spec", default=None, help="study YAML (default: the one `study run` used)")
    rep.add_argument("--jobs", type=positive_int, default=1,
                     help="processes computing the bootstrap intervals, then the tables with their pictures "
                          "(the same numbers with any count)")
    rep.add_argument("--partial", action="store_true",
                     help="report what is done of a study still under way (the rows whose runs are tested)")
    rep.add_argument("--readme", action="append", default=None, metavar="FILE",
                     help="also rewrite this study's generated blocks in FILE (repeatable): the full tables between "
                          "its `study report` marker lines, the tables a `study headline` marker line names "
                          "(e.g. --readme docs/results/paper.md --readme README.md)")
    sta = sub.add_parser("status", help="how far a study folder is: its domains, trainings (the running ones with "
                                        "their iteration and time left) and tests")
    sta.add_argument("folder", help="study folder written by `study run`")
    sta.add_argument("--spec", default=None, help="study YAML (default: the one `study run` used)")
    sta.add_argument("--json", action="store_true", help="print the status as JSON")
    man = sub.add_parser("manifest", help="write CHECKPOINTS/MANIFEST.json: the release checkpoints a spec's runs match")
    man.add_argument("spec")
    man.add_argument("--study", default=None, help="study folder with the runs' within-domain tests")
    pub = sub.add_parser("publish", help="copy a study's finished runs of some tables into the release folder "
                                         "(float16, or float16 for the largest tensors only, where the APs stay put) "
                                         "and write its MANIFEST.json")
    pub.add_argument("spec")
    pub.add_argument("--study", required=True, help="study folder with the finished runs")
    pub.add_argument("--tables", nargs="+", required=True, metavar="PATTERN",
                     help="the tables whose runs to publish (shell patterns, e.g. 'main_*' 'cornerpoint3d_*')")
    pub.add_argument("--checkpoints", default="checkpoints", help="the release folder (default checkpoints)")
    pub.add_argument("--tolerance", type=float, default=0.1,
                     help="largest AP change (points) a float16 storage may cause (default 0.1)")
    pub.add_argument("--jobs", type=positive_int, default=1, help="tests run side by side")
    pub.add_argument("--finished", action="store_true",
                     help="publish the runs that are finished and leave those still training for a later call "
                          "(default: every run of the tables must be finished)")
    for p in (run, lst, gen, rep, sta, man, pub):
        p.add_argument("--root", action="append", default=None, metavar="NAME=PATH",
                       help="the folder of the spec's domain NAME instead of the spec's root (repeatable; "
                            "e.g. --root kitti=/data/kitti for a real dataset)")
    for p in (run, lst, rep, sta, man):
        group = p.add_mutually_exclusive_group()
        group.add_argument("--checkpoints", default="checkpoints",
                           help="folder of release checkpoints to reuse when their config matches a run "
                                "(default checkpoints)")
        group.add_argument("--no-shipped", action="store_true", help="reuse no release checkpoint")


def run(args: argparse.Namespace) -> int:
    from cornerpoint3d.study.domain_roots import parse_roots
    from cornerpoint3d.study.spec import load_study

    roots = parse_roots(args.root)
    if args.study_command == "publish":
        from cornerpoint3d.study.publish import publish, tables_matching

        spec = load_study(args.spec, roots)
        publish(spec, Path(args.study), Path(args.checkpoints), tables_matching(spec, args.tables),
                tolerance=args.tolerance, jobs=args.jobs, finished_only=args.finished)
        return 0
    if args.study_command == "generate":
        from cornerpoint3d.study.runner import generate_domains

        spec = load_study(args.spec, roots)
        names = args.domain or [d.name for d in spec.domains.values() if d.preset is not None]
        generate_domains(spec, {n: tuple(args.split) for n in names} if args.split else names)
        return 0
    shipped = None if args.no_shipped else Path(args.checkpoints)
    if args.study_command == "list":
        from cornerpoint3d.study.runner import commands, report_command

        spec = load_study(args.spec, roots)
        for line in commands(spec, Path(args.out), shipped, roots) + [report_command(spec, Path(args.out), roots,
                                                                                      shipped)]:
            print(line)
        return 0
    if args.study_command == "manifest":
        from cornerpoint3d.study.manifest import write_manifest

        if shipped is None:
            raise InputError("manifest describes a folder of release checkpoints: drop --no-shipped")
        path = write_manifest(load_study(args.spec, roots), Path(args.study) if args.study else None, shipped)
        print(f"study manifest: {path}")
        return 0
    if args.study_command == "run":
        from cornerpoint3d.study.runner import run_study

        slurm = _slurm_options(args)
        run_study(load_study(args.spec, roots), Path(args.out), shipped, train=not args.no_train,
                  jobs=args.jobs, slurm=slurm, device=args.device, processes=args.processes, threads=args.threads)
        if slurm is not None:
            print(f"study: queued -> {args.out} (squeue shows the jobs; once they have ended: cornerpoint3d study "
                  f"report {args.out} --out REPORT_DIR; this same command again submits what ended unfinished)")
            return 0
        print(f"study: done -> {args.out} (report: cornerpoint3d study report {args.out} --out REPORT_DIR)")
        return 0
    if args.study_command == "status":
        from cornerpoint3d.study.status import render_status, study_status

        status = study_status(load_study(_recorded_spec(args), roots), Path(args.folder), shipped)
        print(json.dumps(status.to_json(), indent=1) if args.json else render_status(status))
        return 0
    from cornerpoint3d.study.render import summary_line, update_readme, write_report

    spec_path = _recorded_spec(args)
    for readme in args.readme or []:
        if not Path(readme).is_file():
            raise InputError("no such file", readme)
    report = write_report(load_study(spec_path, roots), Path(args.folder), Path(args.out), shipped,
                          partial=args.partial, jobs=args.jobs)
    if args.readme:
        update_readme([Path(r) for r in args.readme], report)
        print(f"study report: tables written into {', '.join(args.readme)}")
    if sum(report["claims"].values()):
        print(summary_line(report))
    print(f"study report: {args.out}/report.md, {args.out}/index.html")
    return 0


def _recorded_spec(args: argparse.Namespace) -> str:
    """``--spec``, else the spec the study folder's ``study run`` recorded."""
    from cornerpoint3d.study.runner import STUDY_FILE

    if args.spec is not None:
        return args.spec
    record = Path(args.folder) / STUDY_FILE
    if not record.is_file():
        raise InputError(f"not a study folder (no {STUDY_FILE})", args.folder)
    try:
        return json.loads(record.read_text())["spec"]
    except (ValueError, KeyError, TypeError):
        raise InputError(f"{STUDY_FILE} names no spec; give --spec", record) from None


#: ``study run``'s flags of ``--executor slurm`` -> the :class:`SlurmFlags` field each sets
_SLURM_FLAGS = {"slurm_partition": "partition", "slurm_time": "minutes", "slurm_cpus": "cpus", "slurm_gpus": "gpus",
                "slurm_mem": "mem_gb"}


def _slurm_options(args: argparse.Namespace) -> Optional[SlurmFlags]:
    """The ``--slurm-*`` flags of ``study run --executor slurm`` (``None`` for ``local``);
    ``study.slurm.check_gpus`` checks ``--device cuda`` against them and the spec.

    Raises:
        InputError: a ``--slurm-*`` flag without ``--executor slurm``, or ``--jobs`` with it.
    """
    given = {field: getattr(args, flag) for flag, field in _SLURM_FLAGS.items() if getattr(args, flag) is not None}
    if args.executor != "slurm":
        if given:
            flags = ", ".join("--" + f.replace("_", "-") for f in _SLURM_FLAGS if getattr(args, f) is not None)
            raise InputError(f"{flags}: the resources of SLURM jobs, for --executor slurm")
        return None
    if args.jobs != 1:
        raise InputError("--jobs is for --executor local: on SLURM every step is a job of its own")
    return SlurmFlags(**given)
