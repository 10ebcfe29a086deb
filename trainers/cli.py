"""The trainer's command line (``python -m trainers.cli train ...``) and the parser machinery ``iamarl`` reuses.

:func:`build_parser` makes one ``argparse`` parser from subcommand modules: each module
exposes ``register(subparsers)``, which adds its subcommands and sets ``func`` (taking the
parsed ``argparse.Namespace`` and returning an exit code) on each. This package's own list
is :data:`SUBCOMMAND_MODULES` (``train``); the whole ``iamarl`` command, with evaluation
and SUMO, is :mod:`iamarl.cli`, which sits above the trainer and passes its longer list.

:func:`run` is also where errors meet the user: a subcommand that fails with one of
:data:`USER_ERRORS` (bad input, a bad file, a run folder in the wrong state: the project
raises these with a message naming the field or file) prints ``iamarl <command>: error:
<message>`` and exits with code 2, never a traceback. ``IAMARL_DEBUG=1`` re-raises instead,
for a developer who wants the traceback. Other exceptions are bugs and keep theirs.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

SUBCOMMAND_MODULES: tuple[str, ...] = ("trainers.train_cli",)
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, RuntimeError, OSError)
"""What a bad input or file raises (``ConfigError``, ``RunError``, ``SumoError``, ... derive from these)."""
DEBUG_VARIABLE = "IAMARL_DEBUG"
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
    try:
        code: int = args.func(args)
    except USER_ERRORS as error:
        if os.environ.get(DEBUG_VARIABLE, "") not in ("", "0"):
            raise
        message = str(error) or type(error).__name__
        print(f"{parser.prog} {args.command}: error: {message}", file=sys.stderr)
        return 2
    return code


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
