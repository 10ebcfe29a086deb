"""Training throughput of our TRPO against sb3-contrib's TRPO on the same single-agent env.

Both train a ReLU 2 x 128 Gaussian actor and 2 x 128 critic on one R2 robot alone (the
curriculum's stage 1, observation = own state + goal): sb3-contrib through the Gymnasium
view ``robotnav/R2-solo-v0``, ours through the batched twin of the same scenario
(``agent_indices=(0,)``, solo) with the trainer's own rollout + update code. Samples/s =
env steps of training (rollout and update) per second, measured side by side in one
process, alternating, with the same torch thread count; both per wall second and per
second of the process's CPU time (what one core does, so other jobs on the shared
machine count against neither side). sb3-contrib is benchmark-only
(``pip install -e ".[bench]"``).

    nice .venv/bin/python benchmarks/trainer_throughput.py [--threads 1] [--repeats 2]
    # at the tuned configs' batch (trainers/configs/: 64 envs x 64 steps), sb3 with 8 envs:
    nice .venv/bin/python benchmarks/trainer_throughput.py --num-envs 64 --iterations 20 --sb3-envs 8 --sb3-steps 32768

Ours runs as the trainer does by default (``critic_thread``: the critic fits on a second
thread while the actor steps and the next rollout is collected, so two cores work) and
without that (everything on one thread). sb3 runs twice: with its defaults (n_steps 2048,
critic minibatch 128, 10 critic epochs, 15 CG steps, no Fisher subsampling) and
"matched" to our hyper-parameters (10 CG steps, 5 critic epochs in 8 minibatches, Fisher
on every 5th sample, lambda 0.98, 2048 samples per update). With ``--sb3-envs N`` (N > 1) sb3
steps N envs in a ``DummyVecEnv`` (see :mod:`_shared`); its defaults then collect 2048 steps
per env per update. The load average is printed before and after.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from _shared import load_average, make_sb3_env, make_sb3_trpo

import robotnav  # noqa: F401  (registers the Gymnasium ids)
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.registry import make_scenario
from trainers.models import ActorCritic, build_spec
from trainers.rollout import Collector
from trainers.threads import torch_threads
from trainers.update import CriticWorker, Iterations, UpdateSettings, critic_optimizer

ENV_ID = "robotnav/R2-solo-v0"


def ours(
    num_envs: int, steps: int, iterations: int, vf_iters: int = 5, critic_thread: bool = False, seed: int = 0
) -> tuple[float, float]:
    env = BatchedMultiAgentEnv(make_scenario("R2"), num_envs, solo=True, seed=seed, agent_indices=(0,))
    torch.manual_seed(seed)
    spec = build_spec("iatrpo", 1, env.layout, 1, hidden=(128, 128), init_log_std=0.0, obs_clip=10.0, normalize=True)
    model = ActorCritic(spec)
    opt = critic_optimizer(model, 1e-3)
    collector = Collector(env, steps, torch.Generator().manual_seed(seed))
    settings = UpdateSettings(max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=5, backtracks=10, gamma=0.99,
                              lam=0.98, entropy_coef=0.0, normalize_advantages=True, vf_iters=vf_iters,
                              vf_minibatches=8)
    rng = np.random.default_rng(seed)
    worker = CriticWorker() if critic_thread else None
    loop = Iterations(model, opt, collector, settings, rng, worker)  # as the trainer runs its iterations
    try:
        loop.step(prefetch_next=False)  # warm-up
        start, cpu = time.perf_counter(), time.process_time()
        samples = 0
        for i in range(iterations):
            _, stats = loop.step(prefetch_next=i + 1 < iterations)
            samples += int(stats["samples"].sum())
        return samples / (time.perf_counter() - start), samples / (time.process_time() - cpu)
    finally:
        if worker is not None:
            worker.close()


def sb3(total: int, matched: bool, threads: int, num_envs: int = 1, seed: int = 0) -> tuple[float, float]:
    """sb3-contrib TRPO samples/s (wall, CPU) over at least ``total`` env steps (whole rollouts) after a warm-up."""
    with torch_threads(threads):
        # matched: 2048 samples per update, as the first version of this script (see the module docstring)
        model = make_sb3_trpo(make_sb3_env(ENV_ID, num_envs, seed), matched, seed, samples_per_update=2048)
        model.learn(2048)  # warm-up (at least one rollout and update)
        before = model.num_timesteps
        start, cpu = time.perf_counter(), time.process_time()
        model.learn(total, reset_num_timesteps=False)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        samples = model.num_timesteps - before  # whole rollouts: more than ``total`` if a rollout is longer
        return samples / wall, samples / cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads of ours")
    parser.add_argument("--sb3-threads", type=int, default=None, help="torch threads of sb3 (default: --threads)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--sb3-steps", type=int, default=6144, help="sb3 env steps timed (whole rollouts, counted)")
    parser.add_argument("--sb3-envs", type=int, default=1,
                        help="sb3 envs (1: the plain Gymnasium env; more: a DummyVecEnv of that many)")
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--rollout-steps", type=int, default=64)
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--vf-iters", type=int, default=5, help="our critic epochs (default: baselines' 5)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    sb3_threads = args.sb3_threads or args.threads
    results: dict[str, list[tuple[float, float]]] = {
        "sb3 default": [], "sb3 matched": [], "ours": [], "ours, no critic thread": []}
    print(f"before: {load_average()}", flush=True)
    for _ in range(args.repeats):
        results["sb3 default"].append(sb3(args.sb3_steps, False, sb3_threads, args.sb3_envs))
        results["ours"].append(ours(args.num_envs, args.rollout_steps, args.iterations, args.vf_iters, True))
        results["sb3 matched"].append(sb3(args.sb3_steps, True, sb3_threads, args.sb3_envs))
        results["ours, no critic thread"].append(
            ours(args.num_envs, args.rollout_steps, args.iterations, args.vf_iters, False))
    wall = {k: float(np.mean([v[0] for v in vals])) for k, vals in results.items()}
    cpu = {k: float(np.mean([v[1] for v in vals])) for k, vals in results.items()}
    print(f"after: {load_average()}")
    print(f"threads={args.threads} sb3_threads={sb3_threads} sb3_envs={args.sb3_envs}  ours: num_envs={args.num_envs} "
          f"rollout_steps={args.rollout_steps} vf_iters={args.vf_iters}")
    print(f"{'':24s} {'wall samples/s':>15s} {'CPU samples/s':>15s}")
    for key in results:
        print(f"{key:24s} {wall[key]:15.0f} {cpu[key]:15.0f}")
    for mine in ("ours", "ours, no critic thread"):
        for base in ("sb3 default", "sb3 matched"):
            print(f"{mine} / {base}: {wall[mine] / wall[base]:.1f}x wall, {cpu[mine] / cpu[base]:.1f}x CPU")


if __name__ == "__main__":
    main()
