"""One TRPO iteration's learning step on a :class:`~trainers.rollout.RolloutBuffer`, all agents at once.

Order (as OpenAI baselines' ``trpo_mpi``): fold the batch into the observation
normalisers; compute values and bootstraps; GAE; standardise advantages per agent; one
natural-gradient step per agent (CG on the Fisher-vector product of a subsample, step
scaled to the KL bound, backtracking line search); then ``vf_iters`` epochs of Adam on
the critic. Rows where an agent was inactive are masked out of every mean.

The actor step and the critic fit read the same advantages and write disjoint
parameters, so they are independent: given a :class:`CriticWorker`, the critic is fitted
on a second thread while the actor steps on this one (torch releases the GIL inside its
kernels, so two cores do both). Nothing else draws from the critic's minibatch generator
and the kernels are deterministic, so the result is the same, bit for bit, as fitting the
critic after the step (a test checks this); it is only faster. ``while_critic_fits`` lets
the caller use the rest of the critic's time: the trainer collects the next rollout
there, which reads only the actor.

Bootstraps: a step whose agent was truncated uses the critic on ``final_obs``; the last
step of a rollout uses the critic on the observation after it. The centralised critic
needs the others' actions there too: where they were not taken (the final observation of
an ended episode, or the step after the rollout) it uses the others' mean actions.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from trainers.models import ActorCritic
from trainers.rollout import Collector, RolloutBuffer
from trainers.trpo import (
    conjugate_gradient,
    diag_gaussian_entropy,
    diag_gaussian_kl,
    diag_gaussian_log_prob,
    flat_grad,
    flat_params,
    gae,
    gaussian_fisher_vector_product,
    line_search,
    set_flat_params,
)


@dataclass(frozen=True)
class UpdateSettings:
    max_kl: float
    cg_iters: int
    cg_damping: float
    fvp_subsample: int
    backtracks: int
    gamma: float
    lam: float
    entropy_coef: float
    normalize_advantages: bool
    vf_iters: int
    vf_minibatches: int


def masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    """Mean over the last axis of ``x [N, B]`` where ``mask``; 0 for an agent with no rows."""
    m = mask.to(x.dtype)
    return (x * m).sum(-1) / m.sum(-1).clamp(min=1.0)


def agent_major(x: Tensor) -> Tensor:
    """``[T, E, N, ...] -> [N, T * E, ...]``."""
    t, e, n = x.shape[:3]
    return x.permute(2, 0, 1, *range(3, x.dim())).reshape(n, t * e, *x.shape[3:])


def advantages(
    model: ActorCritic, buf: RolloutBuffer, gamma: float, lam: float
) -> tuple[Tensor, Tensor, Tensor]:
    """Agent-major advantages, value targets and values ``[N, T*E]`` of a rollout.

    One critic pass over the observations ``obs[0..T]`` gives V(s_t) and V(s_{t+1}); a
    second, small one covers the final observations of the episodes that ended."""
    t, e, n = buf.rewards.shape
    with torch.no_grad():
        actions = buf.actions.clamp(-1.0, 1.0)
        done_t, done_e = torch.nonzero(buf.done, as_tuple=True)
        final_obs = buf.final_obs[done_t, done_e][None]  # [1, M, N, D]
        final_active = (buf.active[done_t, done_e] & ~buf.terminated[done_t, done_e])[None]
        if model.spec.central_critic:
            # actions not taken (after the rollout, at final observations): the others' mean actions
            tail = torch.cat([buf.obs[t : t + 1], final_obs], dim=1)
            tail_mean, _ = model.mean_log_std(agent_major(tail))
            tail_act = tail_mean.clamp(-1.0, 1.0).reshape(n, 1, -1, 2).permute(1, 2, 0, 3)
            all_actions = torch.cat([actions, tail_act[:, :e]], dim=0)
            final_actions = tail_act[:, e:]
        else:
            all_actions = torch.cat([actions, actions[-1:]], dim=0)
            final_actions = torch.zeros((*final_obs.shape[:-1], 2))
        values_all = model.value(agent_major(buf.obs), agent_major(all_actions), agent_major(buf.active))
        values_all = values_all.reshape(n, t + 1, e).permute(1, 2, 0)  # [T + 1, E, N]
        values_t = values_all[:t]
        next_t = values_all[1:].clone()
        if done_t.numel():
            final_v = model.value(agent_major(final_obs), agent_major(final_actions), agent_major(final_active))
            next_t[done_t, done_e] = final_v.transpose(0, 1)
        ended = buf.terminated | buf.truncated
        adv, ret = gae(buf.rewards, values_t, next_t, buf.terminated, ended, buf.active[:t], gamma, lam)
    return agent_major(adv), agent_major(ret), agent_major(values_t)


def trpo_step(
    model: ActorCritic, obs: Tensor, actions: Tensor, adv: Tensor, mask: Tensor, s: UpdateSettings
) -> dict[str, np.ndarray]:
    """One natural-gradient step of every agent's actor; returns per-agent statistics."""
    params = model.actor_parameters()
    with torch.no_grad():
        # the inputs and the frozen SA mean do not change during the update: compute them once
        x = model.actor_inputs(obs)
        base_mean = model.base.framed_mean(obs) if model.base is not None else None
    actions = model.frame_actions(actions)  # the step works in each agent's frame (trainers.frames)
    n = obs.shape[0]  # an actor shared by every agent takes one step on all their samples (pool_agents)
    x, actions, adv, mask = (model.pool_agents(t) for t in (x, actions, adv, mask))
    base_mean = None if base_mean is None else model.pool_agents(base_mean)

    def policy(inputs: Tensor = x) -> tuple[Tensor, Tensor]:
        mean = model.head(inputs)
        return (mean if base_mean is None else mean + base_mean), model.log_std

    mean0, log_std0 = policy()  # at the old parameters: one forward serves as old policy and for the gradient
    mean_old, log_std_old = mean0.detach(), log_std0.detach().clone()
    logp_old = diag_gaussian_log_prob(actions, mean_old, log_std_old)

    def surrogate(mean: Tensor, log_std: Tensor) -> Tensor:
        ratio = torch.exp(diag_gaussian_log_prob(actions, mean, log_std) - logp_old)
        surr = masked_mean(ratio * adv, mask)
        if s.entropy_coef:
            surr = surr + s.entropy_coef * diag_gaussian_entropy(log_std).squeeze(-1)
        return surr

    def mean_kl(mean: Tensor, log_std: Tensor, mean0: Tensor, sub_mask: Tensor) -> Tensor:
        return masked_mean(diag_gaussian_kl(mean0, log_std_old, mean, log_std), sub_mask)

    surr0 = surrogate(mean0, log_std0)
    grad = flat_grad(surr0.sum(), params)
    surr0 = surr0.detach()
    k = s.fvp_subsample
    x_sub = x[:, ::k]
    mask_sub = mask[:, ::k].to(x_sub.dtype)
    weights = (mask_sub / mask_sub.sum(-1, keepdim=True).clamp(min=1.0)).unsqueeze(-1)
    if model.squashed:  # mean = tanh(f): the Jacobian gains a factor 1 - mean^2 per output
        weights = weights * (1.0 - mean_old[:, ::k] ** 2) ** 2
    lin = model.actor.linearize(x_sub)
    fvp = gaussian_fisher_vector_product(
        lin.jvp, lin.vjp, list(model.actor.parameters()), model.log_std, weights, s.cg_damping
    )
    stepdir, f_stepdir = conjugate_gradient(fvp, grad, s.cg_iters)
    shs = 0.5 * (stepdir * f_stepdir).sum(-1, keepdim=True)
    has_step = (shs > 1e-12) & torch.isfinite(shs)
    # scale so that the quadratic model of the KL, 0.5 x^T F x, equals max_kl at the full step
    scale = torch.where(has_step, torch.sqrt(s.max_kl / shs.clamp(min=1e-12)), torch.zeros_like(shs))
    full_step = (stepdir * scale).detach()
    expected = (grad * full_step).sum(-1)
    theta0 = flat_params(params)

    def evaluate(fraction: Tensor) -> tuple[Tensor, Tensor]:
        set_flat_params(params, theta0 + fraction[:, None] * full_step)
        with torch.no_grad():
            mean, log_std = policy()
            kl = mean_kl(mean, log_std, mean_old, mask)
            return surrogate(mean, log_std) - surr0, kl

    result = line_search(evaluate, expected, s.max_kl, backtracks=s.backtracks)
    set_flat_params(params, theta0 + result.fraction[:, None] * full_step)
    with torch.no_grad():
        entropy = diag_gaussian_entropy(model.log_std).squeeze(-1)
    stats = {
        "kl": result.kl.numpy(),
        "step_fraction": result.fraction.numpy(),
        "improvement": result.improvement.numpy(),
        "entropy": entropy.numpy(),
    }
    return {k: v if v.shape[0] == n else np.repeat(v, n) for k, v in stats.items()}  # per agent


def critic_optimizer(model: ActorCritic, lr: float) -> torch.optim.Optimizer:
    """Adam on the critic's parameters (torch's fused kernel: one pass over all of them per step)."""
    return torch.optim.Adam(model.critic_parameters(), lr=lr, fused=True)


def fit_critic(
    model: ActorCritic,
    optimizer: torch.optim.Optimizer,
    obs: Tensor,
    actions: Tensor,
    active: Tensor,
    returns: Tensor,
    s: UpdateSettings,
    rng: np.random.Generator,
) -> np.ndarray:
    """``vf_iters`` epochs of minibatch Adam on the masked squared error; per-agent last-epoch loss."""
    with torch.no_grad():
        feats = model.critic_features(obs, actions, active)
        base = model.base.value(obs, actions, active) if model.base is not None else torch.zeros_like(returns)
    b = obs.shape[1]
    loss_sum = torch.zeros(obs.shape[0])
    params = model.critic_parameters()
    for _ in range(s.vf_iters):
        order = torch.from_numpy(rng.permutation(b))
        loss_sum = torch.zeros(obs.shape[0])
        for idx in torch.tensor_split(order, s.vf_minibatches):
            v = model.critic(model.critic_norm(feats[:, idx])).squeeze(-1) + base[:, idx]
            per_agent = masked_mean((v - returns[:, idx]) ** 2, active[:, idx])
            optimizer.zero_grad(set_to_none=True)
            per_agent.sum().backward(inputs=params)
            optimizer.step()
            loss_sum += per_agent.detach()
    return (loss_sum / s.vf_minibatches).numpy()


class CriticWorker:
    """One background thread that fits the critic while the actor steps (see the module docstring).

    The thread shares torch's intra-op thread count (``threads``), so a run with it busies
    up to twice that many cores. Use it when the process has a second core to itself: the
    CPU time is about the same, the wall time of an update drops to about the longer of
    the two halves. :meth:`close` it when done."""

    def __init__(self) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="critic")

    def submit(self, fn: Callable[..., np.ndarray], *args: object) -> Future[np.ndarray]:
        return self._pool.submit(fn, *args)

    def close(self) -> None:
        self._pool.shutdown(wait=True)


def update(
    model: ActorCritic,
    optimizer: torch.optim.Optimizer,
    buf: RolloutBuffer,
    s: UpdateSettings,
    rng: np.random.Generator,
    critic_worker: CriticWorker | None = None,
    while_critic_fits: Callable[[], None] | None = None,
) -> dict[str, np.ndarray]:
    """The whole learning step of one iteration (see the module docstring).

    With ``critic_worker`` the critic fit runs on its thread during the actor step and
    then during ``while_critic_fits()`` (which must not touch the critic or the
    normalisers); the call returns when all are done. Without a worker
    ``while_critic_fits`` runs last, so the results are the same either way."""
    t = buf.actions.shape[0]
    obs = agent_major(buf.obs[:t])
    actions = agent_major(buf.actions)
    env_actions = actions.clamp(-1.0, 1.0)
    mask = agent_major(buf.active[:t])
    model.update_normalizers(obs, env_actions, mask)
    adv, ret, _ = advantages(model, buf, s.gamma, s.lam)
    if s.normalize_advantages:
        mu = masked_mean(adv, mask)[:, None]
        sd = torch.sqrt(masked_mean((adv - mu) ** 2, mask))[:, None]
        adv = (adv - mu) / (sd + 1e-8)
    critic_args = (model, optimizer, obs, env_actions, mask, ret, s, rng)
    if critic_worker is None:
        stats = trpo_step(model, obs, actions, adv, mask, s)
        stats["value_loss"] = fit_critic(*critic_args)
        if while_critic_fits is not None:
            while_critic_fits()
    else:
        fitted = critic_worker.submit(fit_critic, *critic_args)
        try:
            stats = trpo_step(model, obs, actions, adv, mask, s)
            if while_critic_fits is not None:
                while_critic_fits()
        finally:
            value_loss = fitted.result()  # always wait: the critic must not change under a later step
        stats["value_loss"] = value_loss
    stats["samples"] = mask.sum(-1).numpy()
    return stats


class Iterations:
    """TRPO iterations on one collector, each collecting the next rollout while its critic fits.

    ``step(prefetch_next=True)`` learns from the pending rollout (collected by the step
    before, or now) and, during the critic fit, collects the next one; the results are
    the same as collecting each rollout at the start of its own iteration (the rollout
    reads only the actor, which has stepped by then). Pass ``prefetch_next=False`` before
    a checkpoint: the collector's saved state must be the one before the next rollout."""

    def __init__(
        self,
        model: ActorCritic,
        optimizer: torch.optim.Optimizer,
        collector: Collector,
        settings: UpdateSettings,
        rng: np.random.Generator,
        critic_worker: CriticWorker | None = None,
    ) -> None:
        self.model, self.optimizer, self.collector = model, optimizer, collector
        self.settings, self.rng, self.critic_worker = settings, rng, critic_worker
        self._next: RolloutBuffer | None = None

    def _collect_next(self) -> None:
        self._next = self.collector.collect(self.model)

    def step(self, prefetch_next: bool = True) -> tuple[RolloutBuffer, dict[str, np.ndarray]]:
        """One iteration: its rollout and the update's statistics."""
        buf = self._next if self._next is not None else self.collector.collect(self.model)
        self._next = None
        stats = update(self.model, self.optimizer, buf, self.settings, self.rng, self.critic_worker,
                       self._collect_next if prefetch_next else None)
        return buf, stats
