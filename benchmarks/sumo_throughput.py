"""SUMO-hosted lane change throughput: env steps per second per traffic level and backend.

For each backend (libsumo, TraCI) and traffic level of the scenario, the script builds
``SumoLaneChangeEnv``, resets it with a fixed seed and steps it with actions cycled from a
pre-generated pool (moderate throttle and steering, so the cars drive across the course
and episodes last 100-200 steps), resetting when an episode ends. Step calls and resets
are timed separately: the step rate is env steps per second of ``step`` alone, the reset
cost is per reset, and "with resets" folds them together at the measured episode length.

Rates are per CPU second (so other jobs on the shared machine count against neither
side): the Python process's CPU time, plus, for TraCI, the SUMO server's CPU time read
from ``/proc/<pid>/stat`` (its work runs in that process). Wall-clock rates are printed too.

Baselines from the same run, same network and routes, no learned cars:

* ``bare``: libsumo ``simulationStep()`` alone;
* ``bare + read``: libsumo ``simulationStep()`` plus reading every vehicle's position,
  speed, angle and size through subscriptions (the SUMO side of one env step).

    nice .venv/bin/python benchmarks/sumo_throughput.py             # the README table
    nice .venv/bin/python benchmarks/sumo_throughput.py --seconds 1 --levels medium
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402  (the thread settings must precede the numpy import)
import datetime  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402

from sumo_scenarios.backend import Simulation, sumo_args  # noqa: E402
from sumo_scenarios.env import SumoLaneChangeEnv  # noqa: E402
from sumo_scenarios.network import ensure_network, sumo_version  # noqa: E402
from sumo_scenarios.scenario_file import load_scenario  # noqa: E402

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def server_cpu(env: SumoLaneChangeEnv) -> float:
    """CPU seconds used so far by the TraCI server process (0 for libsumo)."""
    process = env.simulation.process
    if process is None:
        return 0.0
    with open(f"/proc/{process.pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime, stime


@dataclass
class Row:
    backend: str
    level: str
    steps: int
    step_cpu: float
    step_wall: float
    resets: int
    reset_cpu: float
    vehicles: float

    @property
    def rate(self) -> float:
        return self.steps / self.step_cpu

    @property
    def wall_rate(self) -> float:
        return self.steps / self.step_wall

    @property
    def reset_ms(self) -> float:
        return 1e3 * self.reset_cpu / max(self.resets, 1)

    @property
    def rate_with_resets(self) -> float:
        episode = self.steps / max(self.resets, 1)
        per_step = self.step_cpu / self.steps + self.reset_cpu / max(self.resets, 1) / episode
        return 1.0 / per_step


def measure_env(scenario_name: str, level: str, backend: str, seconds: float, cache_dir: str | None) -> Row:
    env = SumoLaneChangeEnv(load_scenario(scenario_name), level, backend, cache_dir=cache_dir)
    rng = np.random.default_rng(0)
    pool = np.stack([rng.uniform(0.1, 0.5, 4096), rng.uniform(-0.3, 0.3, 4096)], axis=-1)
    env.reset(seed=0)
    for _ in range(50):  # warm-up
        if not env.agents:
            env.reset()
        env.step({a: pool[0] for a in env.agents})
    env.reset(seed=1)
    steps = resets = 0
    step_cpu = step_wall = reset_cpu = 0.0
    vehicles = 0
    k = 0
    while step_cpu < seconds:
        action = pool[k % len(pool)]
        k += 1
        actions = {a: action for a in env.agents}
        c0, s0, w0 = time.process_time(), server_cpu(env), time.perf_counter()
        env.step(actions)
        step_cpu += time.process_time() - c0 + server_cpu(env) - s0
        step_wall += time.perf_counter() - w0
        steps += 1
        vehicles += env.traffic.count
        if not env.agents:
            c0, s0 = time.process_time(), server_cpu(env)
            env.reset()
            reset_cpu += time.process_time() - c0 + server_cpu(env) - s0
            resets += 1
    env.close()
    return Row(backend, level, steps, step_cpu, step_wall, resets, reset_cpu, vehicles / steps)


def measure_bare(
    scenario_name: str, level: str, seconds: float, cache_dir: str | None, read: bool
) -> tuple[float, float]:
    """libsumo steps per CPU second without learned cars (optionally reading every vehicle)."""
    sf = load_scenario(scenario_name)
    files = ensure_network(sf, cache_dir)
    sim = Simulation("libsumo")
    sim.start_or_load(sumo_args(files.net, files.routes_for(level), step_length=0.1, seed=1))
    api = sim.api
    tc = sim._module.constants
    variables = [tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH]
    for _ in range(100):
        api.simulationStep()
    for vid in api.vehicle.getIDList():
        api.vehicle.subscribe(vid, variables)
    steps, vehicles = 0, 0
    c0 = time.process_time()
    while time.process_time() - c0 < seconds:
        api.simulationStep()
        if read:
            for vid in api.simulation.getDepartedIDList():
                api.vehicle.subscribe(vid, variables)
            results = api.vehicle.getAllSubscriptionResults()
            rows = np.array([(*r[tc.VAR_POSITION], r[tc.VAR_SPEED], r[tc.VAR_ANGLE], r[tc.VAR_LENGTH],
                              r[tc.VAR_WIDTH]) for r in results.values()])  # fmt: skip
            vehicles += len(rows)
        else:
            vehicles += api.vehicle.getIDCount()
        steps += 1
    rate = steps / (time.process_time() - c0)
    sim.close()
    return rate, vehicles / steps


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="C2")
    parser.add_argument("--levels", default="none,light,medium,heavy")
    parser.add_argument("--backends", default="libsumo,traci")
    parser.add_argument("--seconds", type=float, default=3.0, help="CPU seconds of stepping per cell")
    parser.add_argument("--cache-dir", default=None)
    args = parser.parse_args(argv)
    levels = args.levels.split(",")
    backends = args.backends.split(",")
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="sumo-bench-")
    print(f"# {datetime.date.today()}  python {platform.python_version()}  numpy {np.__version__}  "
          f"SUMO {sumo_version()}  load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    rows = [measure_env(args.scenario, level, backend, args.seconds, cache_dir)
            for backend in backends for level in levels]  # fmt: skip
    bare = {
        level: tuple(measure_bare(args.scenario, level, args.seconds, cache_dir, read=read) for read in (False, True))
        for level in levels
    }
    by = {(r.backend, r.level): r for r in rows}
    header = ["level", "vehicles"]
    header += [f"{b} steps/s" for b in backends] + [f"{b} wall steps/s" for b in backends]
    header += [f"{b} reset (ms)" for b in backends] + [f"{b} with resets" for b in backends]
    header += ["bare libsumo steps/s", "bare + read steps/s", "libsumo env / bare + read"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for level in levels:
        (bare_rate, bare_vehicles), (read_rate, _) = bare[level]
        first = by[(backends[0], level)]
        cells = [level, f"{first.vehicles:.1f} ({bare_vehicles:.1f} without cars)"]
        cells += [f"{by[(b, level)].rate:,.0f}" for b in backends]
        cells += [f"{by[(b, level)].wall_rate:,.0f}" for b in backends]
        cells += [f"{by[(b, level)].reset_ms:.1f}" for b in backends]
        cells += [f"{by[(b, level)].rate_with_resets:,.0f}" for b in backends]
        lib = by.get(("libsumo", level))
        cells += [f"{bare_rate:,.0f}", f"{read_rate:,.0f}", f"{lib.rate / read_rate:.2f}" if lib else "–"]
        print("| " + " | ".join(cells) + " |")
    print(
        f"\nsteps timed per cell: {args.seconds} CPU s; episodes per cell: "
        + ", ".join(f"{r.backend}/{r.level} {r.resets} (mean {r.steps / max(r.resets, 1):.0f} steps)" for r in rows)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
