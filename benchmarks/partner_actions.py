"""The cost of IATRPO's partner-robust stage 2: the partners' actions and a whole rollout.

Two measurements, side by side in one process (ratios against a baseline of the same run):

1. the partners' actions for the partner envs of one step, three batched ways:
   *stack* (what :class:`trainers.partners.PartnerPool` does: the partners stacked into one
   model along the agent axis, one forward pass on every partner env, the drawn partner
   selected), *group* (one forward pass per partner over the envs that drew it) and *mask*
   (one pass per partner on every partner env, the drawn one picked with a mask);
2. one stage-2 iteration (64 envs x 64 steps, the C2-fixed config), its rollout and its
   update (actor step + critic fit, one thread), with and without partners (share 0.5,
   three partners), the learner a committed stage-2 policy.

    nice .venv/bin/python benchmarks/partner_actions.py [--repeats 5]

Partners and learner: ``results/paper-reproduction/runs/C2-fixed-iatrpo-s{0,1,2,3}``.
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from pathlib import Path

import numpy as np
import torch

from simcore.registry import make_batched
from trainers.checkpoints import load_model_file
from trainers.models import ActorCritic
from trainers.partners import PartnerPool, partner_rng
from trainers.rollout import Collector
from trainers.runfolder import final_model_path
from trainers.update import UpdateSettings, critic_optimizer, update

RUNS = Path(__file__).resolve().parents[1] / "results" / "paper-reproduction" / "runs"


def group_overlay(pool: PartnerPool, obs: torch.Tensor, learner_actions: torch.Tensor) -> torch.Tensor:
    """An alternative: one pass per partner over the partner envs that drew it."""
    c = pool.count
    partner = torch.zeros((c, pool.num_agents, learner_actions.shape[-1]))
    with torch.no_grad():
        for p, model in enumerate(pool.models):
            rows = torch.from_numpy(np.flatnonzero(pool.current == p))
            if rows.numel():
                mean, _ = model.mean_log_std(obs[rows].transpose(0, 1))
                partner[rows] = mean.transpose(0, 1).clamp(-1.0, 1.0)
    out = learner_actions.clone()
    out[:c] = torch.where(pool.partner_slots[:c, :, None], partner, learner_actions[:c])
    return out


def mask_overlay(pool: PartnerPool, obs: torch.Tensor, learner_actions: torch.Tensor) -> torch.Tensor:
    """An alternative: every partner on every partner env, the drawn one selected with a mask."""
    c = pool.count
    x = obs[:c].transpose(0, 1)
    partner = torch.zeros((c, pool.num_agents, learner_actions.shape[-1]))
    with torch.no_grad():
        for p, model in enumerate(pool.models):
            mean, _ = model.mean_log_std(x)
            partner = torch.where(torch.from_numpy(pool.current == p)[:, None, None],
                                  mean.transpose(0, 1).clamp(-1.0, 1.0), partner)
    out = learner_actions.clone()
    plays = pool.partner_slots[:c]
    out[:c] = torch.where(plays[..., None], partner, learner_actions[:c])
    return out


def best_of(repeats: int, fn) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"load average before: {os.getloadavg()}")
    partners = [load_model_file(final_model_path(RUNS / f"C2-fixed-iatrpo-s{s}"))[0] for s in range(3)]
    for model in partners:
        model.freeze()
    learner: ActorCritic = load_model_file(final_model_path(RUNS / "C2-fixed-iatrpo-s3"))[0]
    env = make_batched("C2-fixed", 64, seed=0, solo_goals="own")
    obs = torch.from_numpy(env.reset()[0].astype(np.float32))
    actions = torch.zeros(64, 2, 2)
    pool = PartnerPool(partners, 64, 2, 0.5, partner_rng(0, 2))
    ways = {"stack": pool.overlay, "group": lambda o, a: group_overlay(pool, o, a),
            "mask": lambda o, a: mask_overlay(pool, o, a)}
    reference = ways["group"](obs, actions)
    for name, way in ways.items():
        diff = float((way(obs, actions) - reference).abs().max())
        assert diff < 1e-6, (name, diff)
    steps = 1000
    cost = {name: np.inf for name in ways}
    for _ in range(args.repeats):  # alternate, so load changes hit every way alike
        for name, way in ways.items():
            cost[name] = min(cost[name], best_of(1, lambda way=way: [way(obs, actions) for _ in range(steps)]))
    print("partner actions, 32 partner envs, 3 partners, per step: " + ", ".join(
        f"{name} {1e6 * t / steps:.0f} us ({t / cost['stack']:.2f} x stack)" for name, t in cost.items()))

    settings = UpdateSettings(max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=5, backtracks=10, gamma=0.99,
                              lam=0.98, entropy_coef=0.0, normalize_advantages=True, vf_iters=5, vf_minibatches=8)

    def setup(with_partners: bool) -> tuple[Collector, ActorCritic]:
        env = make_batched("C2-fixed", 64, seed=0, solo_goals="own")
        pool = PartnerPool(partners, 64, 2, 0.5, partner_rng(0, 2)) if with_partners else None
        return Collector(env, 64, torch.Generator().manual_seed(0), pool), copy.deepcopy(learner)

    sides = {False: setup(False), True: setup(True)}
    best = {(side, part): np.inf for side in sides for part in ("rollout", "update")}
    for _ in range(args.repeats):  # alternate the two sides, so load changes hit both alike
        for side, (collector, model) in sides.items():
            t0 = time.perf_counter()
            buf = collector.collect(model)
            t1 = time.perf_counter()
            update(model, critic_optimizer(model, 1e-3), buf, settings, np.random.default_rng(0))
            t2 = time.perf_counter()
            best[side, "rollout"] = min(best[side, "rollout"], t1 - t0)
            best[side, "update"] = min(best[side, "update"], t2 - t1)
    for part in ("rollout", "update"):
        print(f"{part} of 64 envs x 64 steps (best of {args.repeats}): self-play {best[False, part]:.3f} s, "
              f"with partners {best[True, part]:.3f} s (ratio {best[True, part] / best[False, part]:.2f})")
    total = {side: best[side, "rollout"] + best[side, "update"] for side in sides}
    print(f"iteration (rollout + update): self-play {total[False]:.3f} s, with partners {total[True]:.3f} s "
          f"(ratio {total[True] / total[False]:.2f})")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
