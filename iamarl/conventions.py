"""``python -m iamarl.conventions RUN [RUN ...]``: who goes first in each run, against the start.

With ``--partner RUN``, each listed run's agent 0 plays beside the partner's other agents
(the cross-play cell), and a table per team gives, bin by bin, its success, who went first
and its failures by kind.

The analysis is :mod:`evaluation.conventions`; this is its command (it loads the runs, which
the evaluation layer may not).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evaluation.conventions import (
    StartFeature,
    TeamOutcomes,
    goal_distance,
    run_arrival_order,
    run_team_outcomes,
    x_offset,
)
from evaluation.markdown import markdown_table


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iamarl.conventions RUN [RUN ...]``: each run's first arrivals of agent A
    against agent B (default 0 and 1), binned by a start feature: ``x-offset``, ``x[B] - x[A]``
    (the lane change: top minus bottom), or ``goal-distance``, ``|p[B] - g[B]| - |p[A] - g[A]|``
    (positive: A starts nearer its goal; needs fixed goals per agent, as R2 and R3 have).
    With ``--partner RUN``: each run's agent 0 beside RUN's other agents, a table per team
    (success, who went first and the failures, bin by bin)."""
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
    parser.add_argument("--partner", metavar="RUN",
                        help="play each run's agent 0 beside this run's other agents (a cross-play cell) and "
                             "print each team's success and failures per bin")
    args = parser.parse_args(argv)
    a, b = args.agents
    if args.partner is not None:
        partner = load_run(args.partner)
        for path in args.runs:
            run = load_run(path)
            _check_agents(len(run.policies), a, b, path)
            outcomes = run_team_outcomes(run, partner, args.episodes, _feature(run, args.feature, a, b), a, b,
                                         args.edges)
            print(f"{path} (agent 0) x {args.partner} (the others), {args.episodes} episodes:")
            print()
            print("\n".join(team_table(outcomes, a, b)))
            print()
        return 0
    header = " | ".join(f"[{lo:g}, {hi:g})" for lo, hi in zip(args.edges[:-1], args.edges[1:], strict=True))
    print(f"| run | agent 0 first, all | {header} | kind |")
    print("|---" * (len(args.edges) + 2) + "|")
    for path in args.runs:
        run = load_run(path)
        _check_agents(len(run.policies), a, b, path)
        order = run_arrival_order(run, args.episodes, _feature(run, args.feature, a, b), a, b, args.edges)
        cells = " | ".join("–" if np.isnan(v) else f"{100 * v:.0f} % ({n})"
                           for v, n in zip(order.first_share, order.both_arrived, strict=True))
        if not order.both_arrived.sum():  # no episode in which both arrived: nothing to tell
            print(f"| {path} | – | {cells} | no episode with both arrivals |")
            continue
        kind = "fixed" if order.is_fixed() else "situational"
        print(f"| {path} | {100 * order.overall:.1f} % | {cells} | {kind} |")
    return 0


def _check_agents(agents: int, a: int, b: int, path: str) -> None:
    if a == b or not (0 <= a < agents and 0 <= b < agents):
        raise SystemExit(f"--agents must be two different indices in [0, {agents - 1}] for {path}, got {a} {b}")


def team_table(outcomes: TeamOutcomes, a: int, b: int) -> list[str]:
    """A markdown table of ``outcomes``: a row per bin (episodes, success, agent ``a`` first
    among the episodes both arrived, each agent off the course, agent collisions, timeouts)."""
    names = outcomes.agent_names
    order = outcomes.order
    edges = order.edges
    header = ["start bin", "episodes", "success", f"{names[a]} first (both arrived)",
              *(f"{name} broke on the course" for name in names), "agents collided", "timeout"]
    rows = []

    def pct(value: float) -> str:
        return "–" if np.isnan(value) else f"{100 * value:.0f} %"

    for k in range(edges.size - 1):
        low = "-inf" if k == 0 else f"{edges[k]:g}"
        high = "inf" if k == edges.size - 2 else f"{edges[k + 1]:g}"
        first = f"{pct(order.first_share[k])} ({order.both_arrived[k]})"
        cells = [f"[{low}, {high})", str(order.episodes[k]), pct(outcomes.success[k]), first,
                 *(pct(v) for v in outcomes.broken_course[k]), pct(outcomes.broken_agent[k]), pct(outcomes.timeout[k])]
        rows.append(cells)
    return markdown_table(header, rows)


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
