"""How a lane-change run drives in batched traffic: what hits it, and whether it slows for traffic.

Plays one finished run (deterministic policies, env seed 0, one episode per env, no
autoreset; so not the episodes of ``iamarl evaluate``, whose chunks draw derived seeds) at each
traffic level and prints one markdown row per level:

* success and traffic collisions per episode;
* where the vehicle that hits a car is (its centre more than 0.3 units behind, beside, or
  ahead of the car's centre) and in which lane the car's centre is then (its start lane, its
  goal lane, or a lane in between: crossing);
* the share of those hits with the car at top speed (v > 0.95 v_max) and the share where the
  hitting vehicle changed lanes in the four steps before (a MOBIL move into the car);
* the share of car-episodes that slow down by more than 0.3 units/s after speeding up
  (a car that waits for a gap), and the median episode length;
* at cruise (v > 0.95 v_max): the mean acceleration command of the policy, of its frozen
  single-agent module alone (IATRPO), and the share of steps that brake (command < 0).

docs/traffic.md ("Why training in traffic stalls") comes from it::

    .venv/bin/python benchmarks/traffic_behaviour.py results/traffic/runs/C2-fixed-iatrpo-s1 --levels none medium heavy

Written here because the evaluation's rollout (``evaluation.rollout``) keeps episode
summaries only, not the per-step geometry these counts need.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from evaluation.protocols import scenario_of
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.kinematics import V, X, Y
from trainers.policy import LoadedRun, load_run

NEAR = 0.3
"""Along-road offset (units) within which the hitting vehicle counts as beside the car."""


def _actions(run: LoadedRun, obs: np.ndarray, *, sa_only: bool = False) -> np.ndarray:
    return np.stack([p.act(obs[:, i], sa_only=sa_only) for i, p in enumerate(run.policies)], axis=1)


def level_row(run: LoadedRun, level: str, episodes: int) -> dict[str, float]:
    """The counts of one level (see the module docstring)."""
    env = BatchedMultiAgentEnv(scenario_of(run, traffic=level), episodes, seed=0, autoreset=False)
    obs, _ = env.reset(seed=0)
    lane_width = float(env.scenario.config.lane_width)
    top_speed = 0.95 * env.scenario.kinematics.v_max
    start_lane = np.floor(env.state[..., Y] / lane_width).astype(int)
    goal_lane = np.floor(env.goals[..., 1] / lane_width).astype(int)
    entity_y = [env.entities.state[..., Y].copy() for _ in range(5)]
    sa_view = run.algo == "iatrpo"
    hits: dict[str, int] = {"behind": 0, "beside": 0, "ahead": 0, "start": 0, "goal": 0, "crossing": 0,
                            "top": 0, "jumped": 0}
    speeds, cruise_full, cruise_sa = [], [], []
    for _ in range(env.scenario.max_steps):
        actions = _actions(run, obs)
        cruise = env.active & (env.state[..., V] > top_speed)
        cruise_full.append(actions[..., 0][cruise])
        if sa_view:
            cruise_sa.append(_actions(run, obs, sa_only=True)[..., 0][cruise])
        moving = env.active.copy()
        before = env.broken_traffic.copy()
        obs, _, _, _, info = env.step(actions)
        speeds.append(np.where(moving, env.state[..., V], np.nan))
        entity_y = [*entity_y[1:], env.entities.state[..., Y].copy()]
        rows, agents = np.nonzero(env.broken_traffic & ~before)
        if len(rows):
            car = env.state[rows, agents]
            others = env.entities.state[rows]
            distance = np.hypot(others[..., X] - car[:, None, X], others[..., Y] - car[:, None, Y])
            distance[~env.entities.mask[rows]] = np.inf
            nearest = distance.argmin(axis=1)
            dx = others[np.arange(len(rows)), nearest, X] - car[:, X]
            hits["behind"] += int(np.sum(dx < -NEAR))
            hits["ahead"] += int(np.sum(dx > NEAR))
            hits["beside"] += int(np.sum(np.abs(dx) <= NEAR))
            lane = np.floor(car[:, Y] / lane_width).astype(int)
            hits["start"] += int(np.sum(lane == start_lane[rows, agents]))
            hits["goal"] += int(np.sum(lane == goal_lane[rows, agents]))
            hits["crossing"] += int(np.sum((lane != start_lane[rows, agents]) & (lane != goal_lane[rows, agents])))
            hits["top"] += int(np.sum(car[:, V] > top_speed))
            moved = np.abs(entity_y[-1][rows, nearest] - entity_y[0][rows, nearest]) > 0.5 * lane_width
            hits["jumped"] += int(np.sum(moved))
        if not env.active.any():
            break
    total = max(1, hits["behind"] + hits["beside"] + hits["ahead"])
    v = np.array(speeds)
    running_max = np.fmax.accumulate(np.nan_to_num(v, nan=-np.inf), axis=0)
    drop = np.nanmax(running_max - v, axis=0)
    full = np.concatenate(cruise_full)
    row = {
        "success": float(info["success"].mean()),
        "hits per episode": (hits["behind"] + hits["beside"] + hits["ahead"]) / episodes,
        **{f"hit from {k}": hits[k] / total for k in ("behind", "beside", "ahead")},
        **{f"hit in {k} lane": hits[k] / total for k in ("start", "crossing", "goal")},
        "hit at top speed": hits["top"] / total,
        "hitter changed lanes": hits["jumped"] / total,
        "slows > 0.3 after speeding up": float(np.mean(drop > 0.3)),
        "median episode length": float(np.median(info["episode_length"])),
        "cruise accel": float(full.mean()),
        "cruise accel, SA alone": float(np.concatenate(cruise_sa).mean()) if sa_view else float("nan"),
        "cruise steps braking": float(np.mean(full < 0.0)),
    }
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a finished lane-change run folder")
    parser.add_argument("--levels", nargs="+", default=["none", "medium", "heavy"], help="traffic levels")
    parser.add_argument("--episodes", type=int, default=400, help="episodes (envs) per level")
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = load_run(args.run)
    rows = {level: level_row(run, level, args.episodes) for level in args.levels}
    names = list(next(iter(rows.values())))
    print(f"{args.run}, {args.episodes} episodes per level\n")
    print("| " + " | ".join(["measure", *args.levels]) + " |")
    print("|---" * (len(args.levels) + 1) + "|")
    for name in names:
        cells = [f"{rows[level][name]:.3g}" if name in ("hits per episode", "median episode length")
                 else f"{100 * rows[level][name]:.1f} %" if "accel" not in name else f"{rows[level][name]:.3f}"
                 for level in args.levels]
        print("| " + " | ".join([name, *cells]) + " |")


if __name__ == "__main__":
    main()
