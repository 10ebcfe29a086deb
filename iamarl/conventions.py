"""``python -m iamarl.conventions RUN [RUN ...]``: who goes first in each run, against the start.

The analysis is :mod:`evaluation.conventions`; this is its command (it loads the runs, which
the evaluation layer may not).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evaluation.conventions import StartFeature, goal_distance, run_arrival_order, x_offset


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iamarl.conventions RUN [RUN ...]``: each run's first arrivals of agent A
    against agent B (default 0 and 1), binned by a start feature: ``x-offset``, ``x[B] - x[A]``
    (the lane change: top minus bottom), or ``goal-distance``, ``|p[B] - g[B]| - |p[A] - g[A]|``
    (positive: A starts nearer its goal; needs fixed goals per agent, as R2 and R3 have)."""
    import argparse

    from trainers.policy import load_run

    parser = argparse.ArgumentParser(prog="python -m iamarl.conventions", description=main.__doc__)
    parser.add_argument("runs", nargs="+", help="finished run folders")
    parser.add_argument("--episodes", type=int, default=500, help="seeded episodes per run (default 500)")
    parser.add_argument("--feature", choices=("x-offset", "goal-distance"), default="x-offset",
                        help="the start feature the episodes are binned by (default x-offset)")
    parser.add_argument("--agents", type=int, nargs=2, default=[0, 1], metavar=("A", "B"),
                        help="the two agents compared (indices; default 0 1)")
    parser.add_argument("--edges", type=float, nargs="+", default=[-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0],
                        help="bin edges of the start feature (paper units; the outer bins are open-ended)")
    args = parser.parse_args(argv)
    a, b = args.agents
    header = " | ".join(f"[{lo:g}, {hi:g})" for lo, hi in zip(args.edges[:-1], args.edges[1:], strict=True))
    print(f"| run | agent 0 first, all | {header} | kind |")
    print("|---" * (len(args.edges) + 2) + "|")
    for path in args.runs:
        run = load_run(path)
        agents = len(run.policies)
        if a == b or not (0 <= a < agents and 0 <= b < agents):
            raise SystemExit(f"--agents must be two different indices in [0, {agents - 1}] for {path}, got {a} {b}")
        order = run_arrival_order(run, args.episodes, _feature(run, args.feature, a, b), a, b, args.edges)
        cells = " | ".join("–" if np.isnan(v) else f"{100 * v:.0f} % ({n})"
                           for v, n in zip(order.first_share, order.both_arrived, strict=True))
        if not order.both_arrived.sum():  # no episode in which both arrived: nothing to tell
            print(f"| {path} | – | {cells} | no episode with both arrivals |")
            continue
        kind = "fixed" if order.is_fixed() else "situational"
        print(f"| {path} | {100 * order.overall:.1f} % | {cells} | {kind} |")
    return 0


def _feature(run: object, name: str, a: int, b: int) -> StartFeature:
    """The start feature ``name`` of agents ``a`` and ``b`` in ``run``'s scenario."""
    if name == "x-offset":
        return x_offset(a, b)
    from evaluation.protocols import scenario_of

    scenario = scenario_of(run)  # type: ignore[arg-type]
    goals = getattr(scenario, "agent_goals", None)
    if goals is None:
        raise SystemExit(f"--feature goal-distance needs fixed goals per agent (R2, R3); {scenario.name} draws them")
    feature: StartFeature = goal_distance(a, b, goals())
    return feature


if __name__ == "__main__":
    raise SystemExit(main())
