"""The trainer's command line (``python -m trainers.cli train ...``) and the parser machinery ``iamarl`` reuses.

:func:`build_parser` makes one ``argparse`` parser from subcommand modules: each module
exposes ``register(subparsers)``, which adds its subcommands and sets ``func`` (taking the
parsed ``argparse.Namespace`` and returning an exit code) on each. This package's own list
is :data:`SUBCOMMAND_MODULES` (``train``); the whole ``iamarl`` command, with evaluation
and SUMO, is :mod:`iamarl.cli`, which sits above the trainer and passes its longer list.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

SUBCOMMAND_MODULES: tuple[str, ...] = ("trainers.train_cli",)
DESCRIPTION = "Interaction-aware multi-agent RL: train, evaluate and reproduce the paper."


def build_parser(
    modules: Sequence[str] = SUBCOMMAND_MODULES, *, prog: str = "iamarl", description: str = DESCRIPTION
) -> argparse.ArgumentParser:
    """A parser with the subcommands of ``modules`` (in that order)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in modules:
        importlib.import_module(name).register(subparsers)
    return parser


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; no subcommand prints the help (exit code 2)."""
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    code: int = args.func(args)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
