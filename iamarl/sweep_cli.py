"""``iamarl sweep SWEEP.toml``: grids, random draws and Optuna searches over training configs on Ray Tune.

The sweep file is parsed and every trial's config checked first (:mod:`iamarl.distributed.sweepfile`),
then ``--address`` (:mod:`iamarl.distributed.address`); only then is Ray imported and the sweep
run (:mod:`iamarl.distributed.tune_runner`). Format and examples: ``docs/sweeps.md``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

SWEEP_DESCRIPTION = """\
Sweep training configs on Ray Tune: a grid, random draws or an Optuna search over TrainConfig
fields x environments x algorithms x seeds (the sweep file, see docs/sweeps.md). Every trial
is a normal run folder under OUT/runs/; the report is OUT/sweep.md with sweep.csv and
sweep.png. Rerunning the same command after an interruption resumes the sweep: finished
trials are kept, stopped ones resume from their run folders.

examples:
  iamarl sweep trainers/sweeps/example.toml                 # a local Ray instance
  iamarl sweep my-sweep.toml --address 10.0.0.5:6379 --out /shared/sweeps/kl   # a cluster
"""


def register(subparsers: Any) -> None:
    s = subparsers.add_parser("sweep", help="sweep training configs on Ray Tune (grid, random, Optuna; ASHA)",
                              description=SWEEP_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("sweep_file", type=Path, metavar="SWEEP.toml", help="the sweep file (docs/sweeps.md)")
    s.add_argument("--out", type=Path, default=None, help="sweep folder (default sweeps/<sweep name>)")
    s.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="the Ray cluster's head (default: a local Ray instance); OUT must be on a file system "
                        "every node mounts")
    s.add_argument("--no-progress", action="store_true", help="no progress indicator")
    s.set_defaults(func=run_sweep_command)


def run_sweep_command(args: argparse.Namespace) -> int:
    from iamarl.distributed.address import RayMissingError, check_reachable, import_ray
    from iamarl.distributed.sweepfile import parse_sweep

    sweep = parse_sweep(args.sweep_file)
    if args.address is not None:
        check_reachable(args.address)
    import_ray()
    if sweep.search == "optuna":
        try:
            import optuna  # noqa: F401  (Tune's OptunaSearch needs it)
        except ImportError:
            raise RayMissingError('search = "optuna" needs Optuna: pip install -e ".[ray]"') from None
    from iamarl.distributed.tune_runner import run_sweep

    out = args.out or Path("sweeps") / sweep.name
    argv = sys.argv[1:]
    command = shlex.join(["iamarl", *argv[argv.index("sweep"):]] if "sweep" in argv else ["iamarl", "sweep"])
    try:
        report = run_sweep(sweep, out, address=args.address, progress=not args.no_progress, command=command)
    except KeyboardInterrupt:
        print("\ninterrupted; rerun the same command to resume the sweep", file=sys.stderr)
        return 130
    print(report)
    return 0
