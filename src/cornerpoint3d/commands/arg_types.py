"""argparse value types shared by the sub-commands (no heavy imports here)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cornerpoint3d.config_compose import Override


def non_negative_float(text: str) -> float:
    """A finite number >= 0, or an argparse error that quotes the bad value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def int_at_least(minimum: int):
    """An argparse type: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
        return value

    return parse


#: An integer >= 1.
positive_int = int_at_least(1)


def config_override(text: str) -> "Override":
    """``--set KEY=VALUE``: one config override (``config_compose.parse_set``), or an argparse error."""
    from cornerpoint3d.config_compose import parse_set

    try:
        return parse_set(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_set_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """The repeatable ``--set KEY=VALUE`` flag of ``train`` and ``test`` (``what``: what it overrides)."""
    parser.add_argument("--set", dest="set", action="append", type=config_override, default=[],
                        metavar="KEY=VALUE",
                        help=f"override one key of {what} (dotted key, YAML value, e.g. "
                             "model.head.score_threshold=0.2; ~ restores the default); repeatable")
