"""Batched traffic against SUMO: vehicles per km and lane and mean speed, per traffic level.

For each level of the scenario file (default C2), the same file builds both sides:

* SUMO: :class:`sumo_scenarios.env.SumoLaneChangeEnv` (libsumo), ``--episodes`` episodes
  of ``--steps`` steps (episode seeds 0, 1, ...);
* batched: the world of ``ScenarioFile.batched_env(num_envs, traffic=level)``
  (:class:`simcore.traffic.BatchedTraffic`), ``--envs`` envs for one episode of ``--steps``
  steps (seed 0).

Two conditions: ``alone`` (the learned cars are absent after the start clearance: SUMO's
``traffic_baseline`` replay, and the batched provider stepped with no moving car) and
``cars`` (the two learned cars drive straight at full throttle from their starts, the same
starts on both sides for the same seed, until they leave the course; statistics over the
steps in which the episode runs). Density is vehicles on the whole road (upstream, course,
downstream) per km and lane, averaged over steps; speed is the mean over vehicle-steps.
``--curvature K`` bends the course into an arc on both sides (the scenario file's
``road.curvature``: SUMO's edge shape, the batched traffic's road frame); the density's
length stays the road's along its bottom edge (upstream + course + downstream) on both.

    .venv/bin/python benchmarks/traffic_match.py                    # the docs/traffic.md table
    .venv/bin/python benchmarks/traffic_match.py --episodes 5 --levels medium
    .venv/bin/python benchmarks/traffic_match.py --scenario C2-fixed --curvature 0.08
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import tempfile  # noqa: E402

import numpy as np  # noqa: E402

from simcore.entities import EntityBatch  # noqa: E402
from simcore.traffic import BatchedTraffic  # noqa: E402
from sumo_scenarios.env import SumoLaneChangeEnv  # noqa: E402
from sumo_scenarios.scenario_file import ScenarioFile, load_scenario  # noqa: E402

FULL_THROTTLE = np.array([1.0, 0.0])


def road_km_lanes(sf: ScenarioFile) -> float:
    return (sf.road_end - sf.road_start) * sf.units.metres_per_unit / 1000.0 * sf.lane_change.lanes


def sumo_side(sf: ScenarioFile, level: str, episodes: int, steps: int, cache: str) -> dict[str, tuple[float, float]]:
    env = SumoLaneChangeEnv(sf, level, cache_dir=cache)
    out: dict[str, list[dict[str, float]]] = {"alone": [], "cars": []}
    try:
        for k in range(episodes):
            out["alone"].append(env.traffic_baseline(seed=k, steps=steps))
            env.reset(seed=k)
            for _ in range(steps):
                if not env.agents:
                    break
                env.step({a: FULL_THROTTLE for a in env.agents})
            out["cars"].append(dict(env.traffic_stats))
    finally:
        env.close()
    km = road_km_lanes(sf)
    result = {}
    for cond, stats in out.items():
        vehicle_steps = sum(s["vehicle_steps"] for s in stats)
        result[cond] = (
            vehicle_steps / sum(s["steps"] for s in stats) / km,
            sum(s["speed_sum_mps"] for s in stats) / max(vehicle_steps, 1.0),
        )
    return result


def batched_side(sf: ScenarioFile, level: str, envs: int, steps: int) -> dict[str, tuple[float, float]]:
    km = road_km_lanes(sf)
    speed_si = sf.units.metres_per_unit / sf.units.seconds_per_unit
    result = {}
    # alone: the provider on its own, after a start clearance around the cars' starts
    world = sf.batched_env(envs, seed=0, traffic=level)
    world.reset(seed=0)
    provider = world.provider
    assert isinstance(provider, BatchedTraffic)
    batch: EntityBatch = world.entities
    nobody = np.zeros(world.active.shape, dtype=bool)
    count = speed = 0.0
    for _ in range(steps):
        provider.step(world.state, nobody, batch)
        count += batch.mask.sum()
        speed += batch.state[..., 2][batch.mask].sum()
    result["alone"] = (count / steps / envs / km, speed / max(count, 1.0) * speed_si)
    # cars: the world with the two cars at full throttle, until each env's episode ends
    from simcore.batched_env import BatchedMultiAgentEnv

    world = BatchedMultiAgentEnv(sf.lanechange_scenario(level), envs, seed=0, autoreset=False)
    world.reset(seed=0)
    actions = np.broadcast_to(FULL_THROTTLE, (envs, world.num_agents, 2))
    count = speed = 0.0
    env_steps = 0
    for _ in range(steps):
        running = ~world.finished
        if not running.any():
            break
        world.step(actions)
        mask = world.entities.mask & running[:, None]
        env_steps += int(running.sum())
        count += mask.sum()
        speed += world.entities.state[..., 2][mask].sum()
    result["cars"] = (count / max(env_steps, 1) / km, speed / max(count, 1.0) * speed_si)
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="C2")
    parser.add_argument("--levels", nargs="*", default=None)
    parser.add_argument("--episodes", type=int, default=20, help="SUMO episodes per level")
    parser.add_argument("--envs", type=int, default=256, help="batched envs per level")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--curvature", type=float, default=0.0, help="bend the course (1 / radius; 0: straight)")
    args = parser.parse_args(argv)
    sf = load_scenario(args.scenario, {"curvature": args.curvature} if args.curvature else None)
    levels = args.levels or [name for name in sf.level_names if any(sf.per_lane(sf.level(name).density))]
    print(f"scenario {sf.name}: road {sf.road_end - sf.road_start:g} units x {sf.lane_change.lanes} lanes, "
          f"curvature {sf.lane_change.curvature:g}, "
          f"{args.steps} steps; SUMO {args.episodes} episodes, batched {args.envs} envs")  # fmt: skip
    print("| level | nominal veh/km/lane | condition | SUMO veh/km/lane | batched veh/km/lane | "
          "SUMO mean speed m/s | batched mean speed m/s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache:
        for level in levels:
            nominal = float(np.mean(sf.per_lane(sf.level(level).density)))
            sumo = sumo_side(sf, level, args.episodes, args.steps, cache)
            batched = batched_side(sf, level, args.envs, args.steps)
            for cond in ("alone", "cars"):
                (sd, ss), (bd, bs) = sumo[cond], batched[cond]
                print(f"| {level} | {nominal:g} | {cond} | {sd:.1f} | {bd:.1f} | {ss:.2f} | {bs:.2f} |", flush=True)


if __name__ == "__main__":
    main()
