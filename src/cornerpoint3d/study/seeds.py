"""Training seeds of a study's runs: a run's ``seeds`` list expanded into one run per seed.

A run ``NAME`` with ``seeds: [0, 1, 2]`` becomes the runs ``NAME`` (the seed its config already
has, so that run, its id, its folder and a published checkpoint of it stay what they were) and
``NAME@seed<S>`` for every other seed ``S`` (``train.seed`` set to ``S``). A second stage with
``seeds`` starts, for each seed, from its first stage's run of the same seed, so both list the
same seeds. Table rows keep naming ``NAME``: :meth:`~cornerpoint3d.study.spec.StudySpec.members`
gives the runs behind it (docs/studies.md, "Training seeds"). A ``release`` file name stays with
the run of the config's own seed; the others publish as ``NAME@seed<S>.pt``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Dict, Mapping, Tuple, TypeVar

from cornerpoint3d.config_compose import Override
from cornerpoint3d.errors import InputError

#: a :class:`~cornerpoint3d.study.spec.RunSpec` (spec.py imports this module)
Run = TypeVar("Run")

SEED_KEY = ("train", "seed")


def member_name(name: str, seed: int, own_seed: int) -> str:
    """The run of ``name`` trained with ``seed``: ``name`` itself for the config's own seed."""
    return name if seed == own_seed else f"{name}@seed{seed}"


def config_seed(run: Run, augmentations: Mapping[str, Tuple[Override, ...]], path: Path) -> int:
    """``train.seed`` of a run's resolved config (base, augmentation, ``set``)."""
    from cornerpoint3d.engine.config import load_experiment

    overrides = tuple(augmentations.get(run.augmentation, ())) + tuple(run.overrides)
    if any(tuple(key) == SEED_KEY for key, _ in run.overrides):
        raise InputError(f"runs.{run.name}.seeds: the run also sets train.seed; give the seeds in `seeds` only", path)
    try:
        return int(load_experiment(run.config, overrides).train.seed)
    except InputError as e:
        raise InputError(f"runs.{run.name}: {e}", path) from None


def expand_seeds(runs: Dict[str, Run], seeds: Mapping[str, Tuple[int, ...]],
                 augmentations: Mapping[str, Tuple[Override, ...]],
                 path: Path) -> Tuple[Dict[str, Run], Dict[str, Tuple[str, ...]]]:
    """``(runs, seed_groups)``: ``runs`` with each run that lists ``seeds`` replaced, in place,
    by its runs of each seed (module doc), and ``name -> its runs' names`` for those.

    Without any ``seeds`` the runs come back as they are."""
    if not seeds:
        return dict(runs), {}
    own = {name: config_seed(runs[name], augmentations, path) for name in seeds}
    for name, run in runs.items():
        first = run.first_stage
        if first is None or (name not in seeds and first not in seeds):
            continue
        if name not in seeds or first not in seeds or seeds[name] != seeds[first]:
            raise InputError(f"runs.{name}.seeds: a second stage and its first stage ({first}) list the same "
                             f"seeds (here {list(seeds.get(name, ()))} and {list(seeds.get(first, ()))})", path)
    expanded: Dict[str, Run] = {}
    groups: Dict[str, Tuple[str, ...]] = {}
    for name, run in runs.items():
        if name not in seeds:
            expanded[name] = run
            continue
        members = []
        for seed in seeds[name]:
            member = member_name(name, seed, own[name])
            overrides = run.overrides if seed == own[name] else tuple(run.overrides) + ((SEED_KEY, seed),)
            first = member_name(run.first_stage, seed, own[run.first_stage]) if run.first_stage else None
            release = run.release if seed == own[name] else None  # the others: <member>.pt
            expanded[member] = dataclasses.replace(run, name=member, overrides=overrides, first_stage=first, seed=seed,
                                                   release=release)
            members.append(member)
        groups[name] = tuple(members)
    return expanded, groups
