"""Tests of trainers.rollout's exploration noise: independent per step, or AR(1) over an episode."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from simcore.registry import make_batched
from trainers.config import build_config, parse_overrides
from trainers.models import ActorCritic, build_spec
from trainers.rollout import Collector, RolloutBuffer

STEPS, ENVS = 120, 12


def _model() -> ActorCritic:
    torch.manual_seed(0)
    env = make_batched("C2-fixed", 1, seed=0)
    return ActorCritic(build_spec("matrpo", 1, env.layout, env.num_agents, hidden=(16, 16), init_log_std=0.0,
                                  obs_clip=10.0, normalize=True))


def _collector(rho: float) -> Collector:
    return Collector(make_batched("C2-fixed", ENVS, seed=3), STEPS, torch.Generator().manual_seed(5),
                     noise_correlation=rho)


def _noise(model: ActorCritic, buf: RolloutBuffer) -> np.ndarray:
    """The standard normal noise of every stored sample, ``[T, E, N, 2]``: (action - mean) / std."""
    t, e, n, d = buf.obs[:-1].shape
    with torch.no_grad():
        mean, log_std = model.mean_log_std(buf.obs[:-1].reshape(t * e, n, d).transpose(0, 1))
        noise = (buf.actions.reshape(t * e, n, -1).transpose(0, 1) - mean) / log_std.exp()
    return noise.transpose(0, 1).reshape(t, e, n, -1).numpy()


def test_correlated_noise_is_the_ar1_process_of_the_same_fresh_draws_restarted_at_each_episode() -> None:
    model = _model()
    fresh = _noise(model, _collector(0.0).collect(model))  # rho = 0: the fresh draws themselves
    rho = 0.9
    buf = _collector(rho).collect(model)
    noise = _noise(model, buf)
    restarts = np.zeros((STEPS, ENVS), dtype=bool)
    restarts[0] = True
    restarts[1:] = buf.done[:-1].numpy()
    assert 0 < restarts[1:].sum() < restarts[1:].size  # episodes ended inside the rollout
    expected = np.empty_like(noise)
    expected[0] = fresh[0]
    for t in range(1, STEPS):  # the reference recursion, written out step by step
        carried = rho * noise[t - 1] + math.sqrt(1 - rho * rho) * fresh[t]
        expected[t] = np.where(restarts[t][:, None, None], fresh[t], carried)
    np.testing.assert_allclose(noise, expected, atol=2e-5)


def test_correlated_noise_keeps_a_standard_normal_marginal_and_the_asked_lag_one_correlation() -> None:
    model = _model()
    collector = _collector(0.8)
    noise = np.concatenate([_noise(model, collector.collect(model)) for _ in range(4)])
    assert abs(noise.std() - 1.0) < 0.05
    assert abs(noise.mean()) < 0.1
    lag1 = np.corrcoef(noise[1:].ravel(), noise[:-1].ravel())[0, 1]
    assert 0.7 < lag1 < 0.8  # 0.8 between steps of one episode, 0 across the few restarts
    independent = _noise(model, _collector(0.0).collect(model))
    assert abs(np.corrcoef(independent[1:].ravel(), independent[:-1].ravel())[0, 1]) < 0.05


def test_a_collector_restored_from_its_state_continues_the_correlated_noise_exactly() -> None:
    model = _model()
    first = _collector(0.9)
    first.collect(model)
    state = first.state_dict()
    after = first.collect(model)
    actions = after.actions.clone()
    restored = _collector(0.9)
    restored.load_state_dict(state)
    torch.testing.assert_close(restored.collect(model).actions, actions, rtol=0, atol=0)


def test_a_checkpoint_without_noise_state_is_refused_by_a_correlated_collector() -> None:
    model = _model()
    plain = _collector(0.0)
    plain.collect(model)
    with pytest.raises(ValueError, match="exploration_correlation"):
        _collector(0.5).load_state_dict(plain.state_dict())


@pytest.mark.parametrize("rho", [-0.1, 1.0])
def test_a_correlation_outside_zero_to_one_is_a_named_error(rho: float) -> None:
    with pytest.raises(ValueError, match="noise_correlation"):
        _collector(rho)
    with pytest.raises(ConfigError, match="exploration_correlation"):
        build_config(parse_overrides([f"exploration_correlation={rho}"]))
