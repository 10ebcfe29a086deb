"""Where and when each C2-fixed run's cars change lanes in self-play (a quick look for the trials).

For each run folder given: 500 seeded self-play episodes (evaluation seed 0, the policy mean),
and over the successful ones, for the car that starts ahead and the one that starts behind,
the step and the x at which it first crosses y = 1.5 (the line between the goal lanes 0 and
2) and its mean speed until then; ``gap`` is the behind car's crossing step minus the ahead
car's (negative: the car behind crosses first). Written by hand because the cross-play report
counts outcomes, not paths.

    python results/cross-play/manoeuvre_signature.py results/cross-play/runs/C2-fixed-iatrpo+symmetric-s1{0,1,2,3,4}
"""

from __future__ import annotations

import sys

import numpy as np

from evaluation.cross_play import team
from evaluation.protocols import scenario_of
from evaluation.rollout import run_episodes
from trainers.policy import load_run

MIDLINE = 1.5  # y between the goal lanes 0 and 2 of C2-fixed
EPISODES = 500


def crossing(path: np.ndarray, dt: float) -> tuple[float, float, float]:
    """(step, x, mean speed before it) of the first crossing of the midline of one car's path ``[L, 2]``."""
    side = (path[:, 1] - MIDLINE) * (path[0, 1] - MIDLINE)
    hits = np.flatnonzero(side <= 0.0)
    if not len(hits):
        return np.nan, np.nan, np.nan
    step = int(hits[0])
    speed = np.linalg.norm(np.diff(path[: step + 1], axis=0), axis=1) / dt
    return float(step), float(path[step, 0]), float(speed.mean()) if len(speed) else np.nan


def signature(run_dir: str) -> np.ndarray:
    """``[episodes, 6]``: (step, x, speed) of the ahead car, then of the behind car, per successful episode."""
    run = load_run(run_dir)
    scenario = scenario_of(run)
    rollout = run_episodes(scenario, team(run, run), EPISODES, seed=0, record=True)
    assert rollout.trajectories is not None
    trajectories, dt = rollout.trajectories, scenario.kinematics.dt
    rows = []
    for episode in np.flatnonzero(rollout.outcomes.success):
        ahead = int(np.argmax(trajectories.positions[episode, 0, :, 0]))
        rows.append([*crossing(trajectories.path(episode, ahead), dt),
                     *crossing(trajectories.path(episode, 1 - ahead), dt)])
    return np.array(rows, dtype=float).reshape(-1, 6)


def main(run_dirs: list[str]) -> None:
    print("| run | ahead car: step, x, speed | behind car: step, x, speed | gap (steps) |")
    print("|---|---|---|---:|")
    for run_dir in run_dirs:
        s = np.nanmean(signature(run_dir), axis=0)
        name = run_dir.rstrip("/").split("/")[-1]
        ahead, behind = f"{s[0]:.1f}, {s[1]:.2f}, {s[2]:.2f}", f"{s[3]:.1f}, {s[4]:.2f}, {s[5]:.2f}"
        print(f"| {name} | {ahead} | {behind} | {s[3] - s[0]:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
