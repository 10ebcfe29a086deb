"""``python -m iamarl.conventions RUN [RUN ...]``: who goes first in each run, against the start.

The analysis is :mod:`evaluation.conventions`; this is its command (it loads the runs, which
the evaluation layer may not).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evaluation.conventions import run_arrival_order, x_offset


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iamarl.conventions RUN [RUN ...]``: each run's first arrivals of agent 0
    against agent 1, binned by ``x[1] - x[0]`` at the start (the lane change: top minus bottom)."""
    import argparse

    from trainers.policy import load_run

    parser = argparse.ArgumentParser(prog="python -m iamarl.conventions", description=main.__doc__)
    parser.add_argument("runs", nargs="+", help="finished run folders")
    parser.add_argument("--episodes", type=int, default=500, help="seeded episodes per run (default 500)")
    parser.add_argument("--edges", type=float, nargs="+", default=[-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0],
                        help="bin edges of the start x offset (paper units)")
    args = parser.parse_args(argv)
    header = " | ".join(f"[{lo:g}, {hi:g})" for lo, hi in zip(args.edges[:-1], args.edges[1:], strict=True))
    print(f"| run | agent 0 first, all | {header} | kind |")
    print("|---" * (len(args.edges) + 2) + "|")
    for path in args.runs:
        run = load_run(path)
        order = run_arrival_order(run, args.episodes, x_offset(0, 1), 0, 1, args.edges)
        cells = " | ".join("–" if np.isnan(v) else f"{100 * v:.0f} % ({n})"
                           for v, n in zip(order.first_share, order.both_arrived, strict=True))
        if not order.both_arrived.sum():  # no episode in which both arrived: nothing to tell
            print(f"| {path} | – | {cells} | no episode with both arrivals |")
            continue
        kind = "fixed" if order.is_fixed() else "situational"
        print(f"| {path} | {100 * order.overall:.1f} % | {cells} | {kind} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
