"""Tests of trainers.update: the iteration loop that collects the next rollout while the critic fits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from simcore.observation import ObservationLayout
from simcore.registry import make_batched
from trainers.models import ActorCritic, build_spec
from trainers.rollout import Collector, RolloutBuffer
from trainers.update import CriticWorker, Iterations, UpdateSettings, critic_optimizer

SETTINGS = UpdateSettings(
    max_kl=0.01, cg_iters=4, cg_damping=0.1, fvp_subsample=2, backtracks=10, gamma=0.99, lam=0.98,
    entropy_coef=0.0, normalize_advantages=True, vf_iters=2, vf_minibatches=2,
)


def _loop(worker: CriticWorker | None = None) -> tuple[ActorCritic, Iterations]:
    torch.manual_seed(0)
    model = ActorCritic(build_spec("matrpo", 0, ObservationLayout(1), 2, hidden=(16, 16), init_log_std=0.0,
                                   obs_clip=10.0, normalize=True))
    collector = Collector(make_batched("R2", 8, seed=4), 16, torch.Generator().manual_seed(4))
    return model, Iterations(model, critic_optimizer(model, 1e-3), collector, SETTINGS, np.random.default_rng(4),
                             worker)


def _copy(buf: RolloutBuffer) -> tuple[torch.Tensor, ...]:
    """The rollout's tensors as they are now (the collector reuses its two buffers)."""
    return buf.obs.clone(), buf.actions.clone(), buf.rewards.clone()


@pytest.mark.parametrize("threaded", [False, True])
def test_prefetching_the_next_rollout_changes_no_result(threaded: bool) -> None:
    plain_model, plain = _loop()
    plain_rollouts = [_copy(plain.step(prefetch_next=False)[0]) for _ in range(3)]
    worker = CriticWorker() if threaded else None
    try:
        model, loop = _loop(worker)
        rollouts = [_copy(loop.step(prefetch_next=True)[0]) for _ in range(3)]
    finally:
        if worker is not None:
            worker.close()
    for a, b in zip(plain_rollouts, rollouts, strict=True):
        for x, y in zip(a, b, strict=True):
            torch.testing.assert_close(y, x, rtol=0, atol=0)
    for (name, a), (_, b) in zip(plain_model.state_dict().items(), model.state_dict().items(), strict=True):
        torch.testing.assert_close(b, a, rtol=0, atol=0, msg=name)


def test_a_step_without_prefetch_leaves_the_collector_where_a_checkpoint_needs_it() -> None:
    model, loop = _loop()
    loop.step(prefetch_next=True)
    loop.step(prefetch_next=False)  # learns from the prefetched rollout and collects nothing ahead
    model2, loop2 = _loop()
    loop2.step(prefetch_next=False)
    loop2.step(prefetch_next=False)
    state, state2 = loop.collector.state_dict(), loop2.collector.state_dict()
    torch.testing.assert_close(state["obs"], state2["obs"], rtol=0, atol=0)
    torch.testing.assert_close(state["generator"], state2["generator"], rtol=0, atol=0)
    for (name, a), (_, b) in zip(model.state_dict().items(), model2.state_dict().items(), strict=True):
        torch.testing.assert_close(b, a, rtol=0, atol=0, msg=name)
