"""``cornerpoint3d`` command line (also ``python -m cornerpoint3d``).

Each sub-command is a module of this package that exposes two functions,
``add_arguments(parser)`` and ``run(args) -> int``, and calls the library it drives.
Only the chosen command's module is imported, so that ``cornerpoint3d eval`` never
imports torch.

Every :class:`~cornerpoint3d.errors.InputError` becomes a one-line message on
stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import List, Optional

from cornerpoint3d.errors import InputError

#: sub-command -> (module, one-line help)
COMMANDS = {
    "eval": ("cornerpoint3d.commands.eval", "evaluate KITTI-format results: AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS"),
    "sim": ("cornerpoint3d.commands.sim", "generate or describe simulated KITTI/nuScenes/Waymo-like LiDAR domains"),
    "train": ("cornerpoint3d.commands.train", "train a detector from a YAML config (resumable)"),
    "test": ("cornerpoint3d.commands.evaluate_checkpoint",
             "run a checkpoint on a dataset, write predictions and metrics"),
    "predict": ("cornerpoint3d.commands.predict", "detect objects in one point cloud of your own"),
    "viz": ("cornerpoint3d.commands.viz", "BEV pictures of points, boxes and heatmaps"),
    "bench": ("cornerpoint3d.commands.bench", "print speed figures of the evaluator, simulator and models"),
    "study": ("cornerpoint3d.commands.study",
              "run an experiment spec (train, test), say how far it is and report the paper's tables"),
    "demo": ("cornerpoint3d.commands.demo", "the main job on the embedded default (what `make demo` runs)"),
}


def build_parser(argv: List[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cornerpoint3d", description=__doc__.splitlines()[0])
    from cornerpoint3d import __version__

    parser.add_argument("--version", action="version", version=f"cornerpoint3d {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = argv[0] if argv and not argv[0].startswith("-") else None
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:  # only the chosen command's module is imported
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0 if not argv else 2
    try:
        return int(args._run(args) or 0)
    except InputError as e:
        print(f"cornerpoint3d {args.command}: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"cornerpoint3d {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        if not _stdout_closed():
            raise  # another pipe broke (a worker's): a real error
        return 1  # the reader went away (`| head`): nothing to say, nowhere to say it


def _stdout_closed() -> bool:
    """Whether stdout is a pipe whose reader has gone (``poll`` reports an error on its write
    end); if so stdout is pointed at ``/dev/null``, so that the interpreter's last flush at exit
    does not fail again (the recipe of Python's ``signal`` docs)."""
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        broken = any(events & select.POLLERR for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll here, or stdout is no file
        return False
    if broken:
        os.dup2(os.open(os.devnull, os.O_WRONLY), fd)
    return broken


if __name__ == "__main__":
    raise SystemExit(main())
