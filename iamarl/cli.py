"""The ``iamarl`` command (``python -m iamarl``): training, evaluation, the reproduction and SUMO.

Subcommands come from the modules of :data:`SUBCOMMAND_MODULES`, each exposing
``register(subparsers)`` (see :func:`trainers.cli.build_parser`); adding a subcommand
never touches this file beyond that list.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from trainers.cli import build_parser as _build_parser
from trainers.cli import run

SUBCOMMAND_MODULES: tuple[str, ...] = (
    "trainers.train_cli",  # train
    "iamarl.evaluate_cli",  # evaluate, reproduce
    "iamarl.sweep_cli",  # sweep (Ray Tune; the ray extra)
    "iamarl.sumo_eval_cli",  # sumo-eval
    "sumo_scenarios.cli",  # sumo-net
)


def build_parser() -> argparse.ArgumentParser:
    return _build_parser(SUBCOMMAND_MODULES)


def main(argv: Sequence[str] | None = None) -> int:
    from iamarl.reproduce import LOGGERS
    from simcore.progress import log_to_stderr

    log_to_stderr(*LOGGERS)  # the evaluation's and the reproduction's messages, one plain line each
    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
