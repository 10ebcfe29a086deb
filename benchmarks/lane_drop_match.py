"""Batched traffic against SUMO at a lane drop: density per lane before and after the drop,
speeds, where the ending lane empties, the queue at its end, and the flow through the drop.

For each level of a lane-drop scenario file (default ``merge``: four lanes, the top one ending
at x = 6), both sides drive the file's traffic with the learned cars absent:

* SUMO (libsumo, LC2013 and Krauss): ``--episodes`` episodes (SUMO seeds 0, 1, ...), the
  learned cars never inserted (the env's ``insert_learned = False``, as ``traffic_baseline``);
* batched (:class:`simcore.traffic.BatchedTraffic`, IDM and MOBIL with the lane end a standing
  obstacle): ``--envs`` envs of one episode (seed 0), stepped with no moving car.

Both are sampled every step after ``--warmup`` steps, from the same snapshot arithmetic
(:func:`measure`): each vehicle's lane from its centre's y, its x and its speed. The figures:

* ``before`` / ``after``: vehicles per km and lane on the road upstream of the drop
  (``road_start`` to the drop; the ending lane's own figure beside the kept lanes') and
  downstream of it (the drop to ``road_end``);
* ``speed``: mean speed (m/s) of the vehicles before the drop on the kept lanes, on the ending
  lane, and after the drop;
* ``ending lane``: its vehicles per km in the last ``--near`` units before its end against its
  vehicles per km farther up (a ratio below 1: it empties towards its end, as vehicles merge),
  and the share of its vehicles within ``--near`` units of the end that stand (speed below 10 %
  of the speed limit: the queue);
* ``flow``: vehicles per hour through the drop, the sum of the speeds of the vehicles downstream
  of it over that stretch's length (flow = density x speed), all lanes.

    .venv/bin/python benchmarks/lane_drop_match.py                       # the docs/traffic.md table
    .venv/bin/python benchmarks/lane_drop_match.py --levels medium --episodes 3
    .venv/bin/python benchmarks/lane_drop_match.py --strategic-bias 0   # the lane end only an IDM obstacle
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402

from simcore.traffic import BatchedTraffic  # noqa: E402
from sumo_scenarios.env import SumoLaneChangeEnv  # noqa: E402
from sumo_scenarios.scenario_file import ScenarioFile, load_scenario  # noqa: E402

COLUMNS = ("before kept", "before ending", "after", "speed before kept", "speed ending", "speed after",
           "ending near / far", "standing near end", "flow veh/h")  # fmt: skip


@dataclass
class Sums:
    """Running sums over the sampled steps (paper units), one side and level."""

    lanes: int
    steps: int = 0
    before: np.ndarray = field(init=False)  # vehicle-steps per lane, upstream of the drop
    after: np.ndarray = field(init=False)
    speed_before: np.ndarray = field(init=False)  # speed sums per lane, upstream of the drop
    speed_after: float = 0.0
    near: float = 0.0  # ending-lane vehicle-steps within `near` of its end
    far: float = 0.0  # ending-lane vehicle-steps farther up
    standing_near: float = 0.0

    def __post_init__(self) -> None:
        self.before, self.after, self.speed_before = np.zeros(self.lanes), np.zeros(self.lanes), np.zeros(self.lanes)


@dataclass(frozen=True)
class Drop:
    """Where the road loses its top lane(s) (x of the drop, the lanes kept) and the stretches measured."""

    x: float
    kept: int
    lanes: int
    lane_width: float
    road_start: float
    road_end: float
    near: float
    standing_speed: float


def find_drop(sf: ScenarioFile, near: float) -> Drop:
    """The road's first lane drop (a scenario without one is refused by name)."""
    lane = sf.lane_change
    x = 0.0
    for a, b in zip(lane.road_segments, lane.road_segments[1:], strict=False):
        x += float(a.length)
        if b.lanes < a.lanes:
            return Drop(x, b.lanes, lane.lanes, lane.lane_width, sf.road_start, sf.road_end, near,
                        0.1 * sf.road.speed_limit)
    raise SystemExit(f"scenario {sf.name!r} has no lane drop (its [[road.segments]] never lose a lane)")


def measure(sums: Sums, drop: Drop, x: np.ndarray, y: np.ndarray, v: np.ndarray) -> None:
    """Add one step's snapshot (every vehicle's centre x, y and speed, paper units) to ``sums``."""
    sums.steps += 1
    lane = np.clip(np.floor(y / drop.lane_width).astype(int), 0, drop.lanes - 1)
    before = x < drop.x
    sums.before += np.bincount(lane[before], minlength=drop.lanes)
    sums.after += np.bincount(lane[~before], minlength=drop.lanes)
    sums.speed_before += np.bincount(lane[before], weights=v[before], minlength=drop.lanes)
    sums.speed_after += float(v[~before].sum())
    ending = before & (lane >= drop.kept)
    close = ending & (x >= drop.x - drop.near)
    sums.near += float(close.sum())
    sums.far += float((ending & ~close).sum())
    sums.standing_near += float((close & (v < drop.standing_speed)).sum())


def figures(sums: Sums, drop: Drop, sf: ScenarioFile) -> tuple[float, ...]:
    """The table's columns (see the module docstring) from one side's sums."""
    m, mps = sf.units.metres_per_unit, sf.units.metres_per_unit / sf.units.seconds_per_unit
    up_km, down_km = (drop.x - drop.road_start) * m / 1000.0, (drop.road_end - drop.x) * m / 1000.0
    steps = max(sums.steps, 1)
    kept, ending = slice(0, drop.kept), slice(drop.kept, drop.lanes)
    before_kept = sums.before[kept].sum() / steps / up_km / drop.kept
    before_ending = sums.before[ending].sum() / steps / up_km / (drop.lanes - drop.kept)
    after = sums.after[kept].sum() / steps / down_km / drop.kept
    speed_kept = sums.speed_before[kept].sum() / max(sums.before[kept].sum(), 1.0) * mps
    speed_ending = sums.speed_before[ending].sum() / max(sums.before[ending].sum(), 1.0) * mps
    speed_after = sums.speed_after / max(sums.after.sum(), 1.0) * mps
    near_km, far_km = drop.near * m / 1000.0, (drop.x - drop.near - drop.road_start) * m / 1000.0
    ratio = (sums.near / near_km) / max(sums.far / far_km, 1e-9)
    standing = sums.standing_near / max(sums.near, 1.0)
    flow = sums.speed_after / steps / (drop.road_end - drop.x) / sf.units.seconds_per_unit * 3600.0
    return (before_kept, before_ending, after, speed_kept, speed_ending, speed_after, ratio, standing, flow)


def sumo_side(sf: ScenarioFile, drop: Drop, level: str, episodes: int, steps: int, warmup: int,
              cache: str) -> Sums:  # fmt: skip
    env = SumoLaneChangeEnv(sf, level, cache_dir=cache)
    sums = Sums(drop.lanes)
    try:
        for k in range(episodes):
            env.provider.insert_learned = False  # as traffic_baseline: the learned cars never enter
            env.reset(seed=k)
            for t in range(steps):
                env.provider.replay_without_learned(1)
                if t >= warmup and env.traffic.count:
                    state = env.traffic.state
                    measure(sums, drop, state[:, 0], state[:, 1], state[:, 2])
    finally:
        env.provider.insert_learned = True
        env.close()
    return sums


def batched_side(sf: ScenarioFile, drop: Drop, level: str, envs: int, steps: int, warmup: int,
                 strategic_bias: float | None = None) -> Sums:  # fmt: skip
    world = sf.batched_env(envs, seed=0, traffic=level)
    provider = world.provider
    assert isinstance(provider, BatchedTraffic)
    if strategic_bias is not None:  # read at every step (validated by the config)
        provider.config = dataclasses.replace(provider.config, strategic_bias=strategic_bias)
    world.reset(seed=0)
    batch = world.entities
    nobody = np.zeros(world.active.shape, dtype=bool)
    sums = Sums(drop.lanes)
    for t in range(steps):
        provider.step(world.state, nobody, batch)
        if t >= warmup:
            mask = batch.mask
            state = batch.state[mask]
            measure(sums, drop, state[:, 0], state[:, 1], state[:, 2])
    sums.steps = (steps - warmup) * envs  # a step per env
    return sums


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="merge")
    parser.add_argument("--levels", nargs="*", default=None)
    parser.add_argument("--episodes", type=int, default=5, help="SUMO episodes per level")
    parser.add_argument("--envs", type=int, default=64, help="batched envs per level")
    parser.add_argument("--steps", type=int, default=400, help="steps per episode")
    parser.add_argument("--warmup", type=int, default=100, help="steps before sampling starts")
    parser.add_argument("--near", type=float, default=3.0, help="units before the lane's end that count as near")
    parser.add_argument("--strategic-bias", type=float, default=None,
                        help="the batched TrafficConfig.strategic_bias (default: its own; 0: no strategic changes)")
    args = parser.parse_args(argv)
    if not 0 <= args.warmup < args.steps:
        raise SystemExit(f"--warmup must be in [0, --steps) = [0, {args.steps}), got {args.warmup}")
    sf = load_scenario(args.scenario)
    drop = find_drop(sf, args.near)
    levels = args.levels or [name for name in sf.level_names if any(sf.per_lane(sf.level(name).density))]
    print(f"scenario {sf.name}: {drop.lanes} lanes, {drop.kept} kept from x = {drop.x:g} "
          f"(road {drop.road_start:g} .. {drop.road_end:g} units); {args.steps} steps, sampled after "
          f"{args.warmup}; SUMO {args.episodes} episodes, batched {args.envs} envs")  # fmt: skip
    print("| level | side | " + " | ".join(COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    with tempfile.TemporaryDirectory() as cache:
        for level in levels:
            for side, sums in (("SUMO", sumo_side(sf, drop, level, args.episodes, args.steps, args.warmup, cache)),
                               ("batched", batched_side(sf, drop, level, args.envs, args.steps, args.warmup,
                                                        args.strategic_bias))):
                cells = figures(sums, drop, sf)
                text = [f"{c:.1f}" for c in cells[:3]] + [f"{c:.2f}" for c in cells[3:8]] + [f"{cells[8]:.0f}"]
                print(f"| {level} | {side} | " + " | ".join(text) + " |", flush=True)


if __name__ == "__main__":
    main()
