"""Cost of the set modules (deep sets, attention) against the paper's MLP, in one process.

For each multi-agent module it builds the model of IATRPO's stage 2 (the MA residual on a
frozen SA MLP) and of MATRPO (full-observation actor, centralised critic) on R3's layout
(3 agents, K = 2 others each) and times, on the same random observations (a batch of
``--envs x --steps`` samples per agent, as one iteration of the tuned R3 configs):

* ``rollout``: the policy's forward pass on one rollout step (``--envs`` rows per agent, no grad);
* ``fwd+bwd``: the actor's forward and backward pass on the whole batch (the surrogate's gradient);
* ``trpo step``: one natural-gradient step (Jacobian products of the Fisher on every 5th
  sample, 10 conjugate-gradient steps, the line search) (``trainers.update.trpo_step``);
* ``critic epoch``: one epoch of the critic fit (8 minibatches of Adam).

The modules are timed alternately, ``--repeats`` times each after one warm-up round, and the medians are printed
with their ratio to the MLP of the same run, both in wall seconds and in this process's
CPU seconds (other jobs on a shared machine count against neither), with the load average
before and after (what ``uptime`` prints).

    nice -n 5 .venv/bin/python benchmarks/set_module_cost.py [--repeats 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
from _shared import load_average

from simcore.observation import OTHER_DIM, PRESENT, ObservationLayout
from trainers.algorithms import get_algorithm
from trainers.model_spec import ModelSettings
from trainers.models import ActorCritic, stage2_from_stage1
from trainers.threads import torch_threads
from trainers.update import UpdateSettings, critic_optimizer, fit_critic, trpo_step

MODULES = ("mlp", "deepsets", "attention")
N, K = 3, 2  # R3


def _model(algo: str, module: str) -> ActorCritic:
    settings = ModelSettings(hidden=(128, 128), init_log_std=0.0, obs_clip=10.0, normalize=True, ma_module=module)
    algorithm, layout = get_algorithm(algo), ObservationLayout(K)
    if algo == "iatrpo":
        stage1 = ActorCritic(algorithm.model_spec(1, layout, N, settings))
        return stage2_from_stage1(stage1, algorithm.model_spec(2, layout, N, settings, stage1.spec))
    return ActorCritic(algorithm.model_spec(0, layout, N, settings))


def _batch(b: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    first = ObservationLayout(K).others.start
    obs = torch.randn(N, b, ObservationLayout(K).size, generator=g)
    slots = obs[..., first:].reshape(N, b, K, OTHER_DIM)
    present = (torch.rand(N, b, K, generator=g) > 0.2).to(obs.dtype)
    slots[..., PRESENT] = present
    slots[..., :PRESENT] *= present.unsqueeze(-1)
    actions = torch.rand(N, b, 2, generator=g) * 2 - 1
    adv = torch.randn(N, b, generator=g)
    return obs, actions, adv, torch.ones(N, b, dtype=torch.bool)


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    settings = UpdateSettings(max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=5, backtracks=10, gamma=0.99,
                              lam=0.98, entropy_coef=0.0, normalize_advantages=True, vf_iters=1, vf_minibatches=8)
    obs, actions, adv, mask = _batch(args.envs * args.steps)
    step_obs = obs[:, : args.envs]
    returns = torch.randn(N, obs.shape[1])
    print(f"before: {load_average()}; R3 layout (N = {N}, K = {K}), {obs.shape[1]} samples per agent, "
          f"{args.threads} torch thread(s)")
    with torch_threads(args.threads):
        cases: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
        models = {(algo, m): _model(algo, m) for algo in ("iatrpo", "matrpo") for m in MODULES}
        for model in models.values():
            model.update_normalizers(obs, actions, mask)
        for r in range(args.repeats + 1):  # the first round warms up (allocations, kernels) and is not counted
            for (algo, module), model in models.items():
                torch.manual_seed(r)
                state = {k: v.clone() for k, v in model.state_dict().items()}

                def rollout(model: ActorCritic = model) -> None:
                    with torch.no_grad():
                        model.mean_log_std(step_obs)

                def forward_backward(model: ActorCritic = model) -> None:
                    mean, _ = model.mean_log_std(obs)
                    mean.square().sum().backward(inputs=list(model.actor.parameters()))

                def step(model: ActorCritic = model) -> None:
                    trpo_step(model, obs, actions, adv, mask, settings)

                def critic(model: ActorCritic = model, r: int = r) -> None:
                    fit_critic(model, critic_optimizer(model, 1e-3), obs, actions, mask, returns, settings,
                               np.random.default_rng(r))

                for name, fn in (("rollout", rollout), ("fwd+bwd", forward_backward), ("trpo step", step),
                                 ("critic epoch", critic)):
                    timing = _timed(fn)
                    if r > 0:
                        cases.setdefault((algo, name, module), []).append(timing)
                model.load_state_dict(state)  # every repeat from the same parameters
    print(f"after: {load_average()}")
    print("| model | part | module | wall ms | x MLP | CPU ms | x MLP |")
    print("|---|---|---|---:|---:|---:|---:|")
    parts = ("rollout", "fwd+bwd", "trpo step", "critic epoch")
    order = sorted(cases, key=lambda c: (c[0], parts.index(c[1]), MODULES.index(c[2])))
    for algo, name, module in order:
        times = cases[(algo, name, module)]
        wall = statistics.median(t[0] for t in times) * 1e3
        cpu = statistics.median(t[1] for t in times) * 1e3
        base = cases[(algo, name, "mlp")]
        base_wall = statistics.median(t[0] for t in base) * 1e3
        base_cpu = statistics.median(t[1] for t in base) * 1e3
        print(f"| {algo} | {name} | {module} | {wall:.1f} | {wall / base_wall:.2f} | {cpu:.1f} | "
              f"{cpu / base_cpu:.2f} |")


if __name__ == "__main__":
    main()
