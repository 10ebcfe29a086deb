"""The ``iamarl`` command line: one parser, subcommands contributed by their own modules.

Each module in :data:`SUBCOMMAND_MODULES` exposes ``register(subparsers)``, which adds
its subcommands and sets ``func`` (taking the parsed ``argparse.Namespace`` and returning
an exit code) on each. Adding a subcommand never touches this file beyond that list.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

SUBCOMMAND_MODULES: tuple[str, ...] = (
    "trainers.train_cli",
    "trainers.evaluation.cli",
    "sumo_scenarios.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="iamarl",
        description="Interaction-aware multi-agent RL: train, evaluate and reproduce the paper.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name != name:
                raise
            continue  # that part of the CLI has not landed yet
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
