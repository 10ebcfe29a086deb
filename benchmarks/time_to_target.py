"""Time to target on the solo tasks: our IATRPO stage 1 against sb3-contrib's TRPO, side by side.

For each solo task (the curriculum's stage 1 of ``trainers/configs/<env>-iatrpo.toml``: R2,
C2-fixed with ``solo_goals = "own"``, C2), both sides train from scratch and the script
reports the wall seconds (and this process's CPU seconds, all threads) and env steps until
the goal-reach rate first reaches the target (default 90 %), with a time cap, and the
training samples/s on the way.

* **Ours** is what a user runs: ``trainers.api.train(env, "iatrpo", seed, run_dir)`` with
  the tuned config (64 envs x 64 steps per iteration, every TrainConfig default, so the
  critic thread is on), into a fresh temporary run folder (metrics, checkpoints, curves and
  all), watched through ``on_iteration``. Stage 1 trains every agent at once, each alone
  in its own world; the target is met when *every* agent's rate is at the target.
* **sb3-contrib TRPO** trains one agent (``--sb3-agent``, default the first) through the
  Gymnasium view of the same solo task (``robotnav/R2-solo-v0``, ``lanechange/C2-fixed-solo-v0``,
  ``lanechange/C2-solo-v0`` with the config's env settings), 8 envs in a ``DummyVecEnv``
  (``--sb3-envs``), our network (ReLU 2 x 128 actor and critic), its defaults (2048 steps per
  env per update, ...); with ``--matched`` also matched to our hyper-parameters, one
  update per 4,096 env steps as ours (see ``_shared.sb3_matched_kwargs``).

**The rate, the same on both sides:** the fraction of the episodes that ended within a
block of ``W`` env steps of one agent (W = num_envs x rollout_steps = 4,096, i.e. one of our
iterations; for sb3 8 envs x 512 steps) that ended with the agent at its goal, checked at
the end of every block. For ours that is the trainer's ``reach_<agent>`` column. Time runs
from the call that builds the trainer (env, model) to the end of the block that met the
target. Both sides use the same torch intra-op thread count (``--threads``, default 1); the
runs alternate (ours, sb3, [sb3 matched]) for each task and repeat. The load average is
printed before and after every run (the machine may be shared).

    nice .venv/bin/python benchmarks/time_to_target.py [--tasks R2 C2-fixed C2] [--repeats 2]
        [--target 0.9] [--cap 180] [--matched] [--sides ours "sb3 defaults" "sb3 matched"]
        [--json benchmarks/results/time_to_target.json]

sb3-contrib is benchmark-only (the ``[bench]`` extra of ``pyproject.toml``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from _shared import load_average, make_sb3_env, make_sb3_trpo

import lanechange  # noqa: F401  (registers the Gymnasium ids)
import robotnav  # noqa: F401  (registers the Gymnasium ids)
from simcore.atomic import atomic_write_text
from simcore.registry import make_scenario
from trainers.api import resolve_config, train
from trainers.threads import torch_threads

#: task -> the Gymnasium id of its solo single-agent view (the env x "iatrpo" config gives the rest).
SOLO_IDS = {"R2": "robotnav/R2-solo-v0", "C2-fixed": "lanechange/C2-fixed-solo-v0", "C2": "lanechange/C2-solo-v0"}

SIDES = ("ours", "sb3 defaults", "sb3 matched")


@dataclass
class Outcome:
    """One side's run on one task: whether and when the target was met, and the blocks on the way."""

    task: str
    side: str
    reached: bool
    seconds: float  # wall seconds to the target (or to the stop)
    cpu_seconds: float  # this process's CPU seconds (all threads) over the same span
    env_steps: int  # env steps of one agent to the target (or to the stop)
    samples_per_s: float  # agent-steps of training per wall second (all agents trained)
    stopped: str  # "target", "cap" or "end of stage 1"
    load_before: str
    load_after: str = ""
    blocks: list[dict[str, Any]] = field(default_factory=list)  # per block: env_steps, seconds, rates


class _Stop(Exception):
    """Raised from the trainer's ``on_iteration`` to end a run early (target met, cap or end of stage 1)."""


def ours(task: str, seed: int, target: float, cap: float, threads: int) -> Outcome:
    """Our IATRPO through ``trainers.api.train`` into a temporary run folder, stopped at the target."""
    agents = make_scenario(task).agent_names
    stage1 = resolve_config(task, "iatrpo", seed).stage1_iterations
    out = Outcome(task, "ours", False, math.nan, math.nan, 0, math.nan, "end of stage 1", load_average())

    def watch(row: dict[str, Any]) -> None:
        elapsed = time.perf_counter() - start
        rates = [float(row[f"reach_{a}"]) for a in agents]
        out.blocks.append({"env_steps": int(row["env_steps"]), "seconds": elapsed, "rates": rates})
        out.seconds, out.env_steps = elapsed, int(row["env_steps"])
        out.cpu_seconds = time.process_time() - cpu
        out.samples_per_s = row["agent_steps"] / row["wall_time"]
        if all(r >= target for r in rates):  # NaN (no episode ended) compares False
            out.reached, out.stopped = True, "target"
        elif elapsed >= cap:
            out.stopped = "cap"
        elif row["iteration"] < stage1:
            return
        raise _Stop

    with tempfile.TemporaryDirectory(prefix="ttt-") as tmp:
        start, cpu = time.perf_counter(), time.process_time()
        with contextlib.suppress(_Stop):
            train(task, "iatrpo", seed, Path(tmp) / "run", {"threads": threads}, progress=False, on_iteration=watch)
    out.load_after = load_average()
    return out


def sb3(task: str, seed: int, target: float, cap: float, threads: int, num_envs: int, agent: int,
        matched: bool) -> Outcome:
    """sb3-contrib TRPO on one agent of the solo task, stopped at the target or the cap."""
    from stable_baselines3.common.callbacks import BaseCallback

    cfg = resolve_config(task, "iatrpo", seed)
    window = cfg.num_envs * cfg.rollout_steps
    if window % num_envs:
        raise ValueError(f"--sb3-envs must divide the block of {window} env steps, got {num_envs}")
    out = Outcome(task, "sb3 matched" if matched else "sb3 defaults", False, math.nan, math.nan, 0, math.nan, "cap",
                  load_average())

    class Window(BaseCallback):  # type: ignore[misc]
        """Counts the episodes ended (and reached) per block of ``window`` env steps; stops at the target."""

        def __init__(self) -> None:
            super().__init__()
            self.ended = self.reached = self.steps = 0

        def _on_step(self) -> bool:
            dones = np.asarray(self.locals["dones"])
            infos = self.locals["infos"]
            for i in np.flatnonzero(dones):
                self.ended += 1
                self.reached += bool(infos[i]["success"])
            self.steps += num_envs
            if self.steps % window:
                return True
            elapsed = time.perf_counter() - start
            rate = self.reached / self.ended if self.ended else math.nan
            out.blocks.append({"env_steps": self.steps, "seconds": elapsed, "rates": [rate]})
            out.seconds, out.env_steps, out.samples_per_s = elapsed, self.steps, self.steps / elapsed
            out.cpu_seconds = time.process_time() - cpu
            self.ended = self.reached = 0
            if rate >= target:
                out.reached, out.stopped = True, "target"
                return False
            return elapsed < cap

    with torch_threads(threads):
        start, cpu = time.perf_counter(), time.process_time()
        env = make_sb3_env(SOLO_IDS[task], num_envs, seed, {"agent": agent, **cfg.env_config})
        model = make_sb3_trpo(env, matched, seed, samples_per_update=window)
        model.learn(10**9, callback=Window())
    out.load_after = load_average()
    return out


def _summary(outcomes: list[Outcome]) -> str:
    lines = ["| task | side | reached | wall s to target | CPU s | env steps to target | samples/s "
             "| load before / after |", "|---|---|---|---:|---:|---:|---:|---|"]
    for o in outcomes:
        reached = "yes" if o.reached else f"no ({o.stopped})"
        lines.append(f"| {o.task} | {o.side} | {reached} | {o.seconds:.1f} | {o.cpu_seconds:.1f} | {o.env_steps:,} | "
                     f"{o.samples_per_s:,.0f} | {o.load_before[13:]} / {o.load_after[13:]} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=sorted(SOLO_IDS), default=["R2", "C2-fixed", "C2"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--target", type=float, default=0.9, help="goal-reach rate to reach, in (0, 1]")
    parser.add_argument("--cap", type=float, default=180.0, help="wall seconds per run before giving up")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads of both sides")
    parser.add_argument("--sb3-envs", type=int, default=8, help="envs of sb3's DummyVecEnv")
    parser.add_argument("--sb3-agent", type=int, default=0, help="index of the agent sb3 trains")
    parser.add_argument("--matched", action="store_true", help="also run sb3 matched to our hyper-parameters")
    parser.add_argument("--sides", nargs="+", choices=SIDES, default=list(SIDES[:2]),
                        help="which trainers run, in this order (default: ours, sb3 defaults)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first repeat (repeat r uses seed + r)")
    parser.add_argument("--json", type=Path, default=None, help="write every outcome (with its blocks) here")
    args = parser.parse_args()
    if not 0.0 < args.target <= 1.0:
        parser.error(f"--target must be in (0, 1], got {args.target}")
    if args.cap <= 0 or args.repeats < 1 or args.threads < 1 or args.sb3_envs < 1:
        parser.error("--cap, --repeats, --threads and --sb3-envs must be positive")
    sides = [*args.sides, *(["sb3 matched"] if args.matched and "sb3 matched" not in args.sides else [])]
    outcomes: list[Outcome] = []
    for r in range(args.repeats):
        for task in args.tasks:
            seed = args.seed + r
            for side in sides:
                if side == "ours":
                    outcome = ours(task, seed, args.target, args.cap, args.threads)
                else:
                    outcome = sb3(task, seed, args.target, args.cap, args.threads, args.sb3_envs, args.sb3_agent,
                                  side == "sb3 matched")
                outcomes.append(outcome)
                print(f"seed {seed} {outcome.task:8s} {outcome.side:12s} reached={outcome.reached} "
                      f"{outcome.seconds:6.1f} s ({outcome.cpu_seconds:6.1f} CPU s) {outcome.env_steps:>9,} env steps "
                      f"{outcome.samples_per_s:>8,.0f} samples/s  ({outcome.load_before} -> {outcome.load_after})",
                      flush=True)
    print(_summary(outcomes))
    if args.json is not None:
        atomic_write_text(args.json, json.dumps([asdict(o) for o in outcomes], indent=1) + "\n")


if __name__ == "__main__":
    main()
