"""The algorithms' models: stacking, the IATRPO stage-2 start, frozen SA, the MATRPO critic input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from simcore.observation import ObservationLayout
from simcore.registry import make_batched
from trainers.models import ActorCritic, build_spec, stage2_from_stage1
from trainers.networks import RunningNorm, slice_agents
from trainers.rollout import Collector
from trainers.update import UpdateSettings, update

SETTINGS = UpdateSettings(
    max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=5, backtracks=10, gamma=0.99, lam=0.98,
    entropy_coef=0.0, normalize_advantages=True, vf_iters=2, vf_minibatches=2,
)


def _spec(algo: str, stage: int, n: int = 2, base=None):  # type: ignore[no-untyped-def]
    return build_spec(algo, stage, ObservationLayout(n - 1), n, hidden=(16, 16), init_log_std=0.0, obs_clip=10.0,
                      normalize=True, base=base)


def _trained_stage1(seed: int = 0) -> ActorCritic:
    torch.manual_seed(seed)
    env = make_batched("R2", 8, solo=True, seed=seed)
    model = ActorCritic(_spec("iatrpo", 1))
    opt = torch.optim.Adam(model.critic_parameters(), lr=1e-3)
    collector = Collector(env, 16, torch.Generator().manual_seed(seed))
    update(model, opt, collector.collect(model), SETTINGS, np.random.default_rng(seed))  # non-trivial weights
    return model


def test_stacked_agents_match_their_single_agent_slices() -> None:
    torch.manual_seed(0)
    model = ActorCritic(_spec("independent", 0, n=3))
    obs = torch.randn(3, 5, model.spec.obs_dim)
    model.update_normalizers(obs, None, torch.ones(3, 5, dtype=torch.bool))
    mean, _ = model.mean_log_std(obs)
    values = model.value(obs)
    for i in range(3):
        single = ActorCritic(build_spec("independent", 0, ObservationLayout(2), 1, hidden=(16, 16),
                                        init_log_std=0.0, obs_clip=10.0, normalize=True))
        # same obs width as the 3-agent layout
        single.load_state_dict(slice_agents(model.state_dict(), i))
        m, _ = single.mean_log_std(obs[i : i + 1])
        torch.testing.assert_close(m[0], mean[i])
        torch.testing.assert_close(single.value(obs[i : i + 1])[0], values[i])


def test_stage2_starts_exactly_at_the_stage1_policy_and_value() -> None:
    stage1 = _trained_stage1()
    stage2 = stage2_from_stage1(stage1, _spec("iatrpo", 2, base=stage1.spec))
    env = make_batched("R2", 32, seed=3)
    obs, _ = env.reset()
    for _ in range(5):
        obs, *_ = env.step(np.random.default_rng(0).uniform(-1, 1, size=(32, 2, 2)))
    x = torch.from_numpy(obs.astype(np.float32)).transpose(0, 1)
    assert bool((x[..., ObservationLayout(1).others][..., -1] == 1).any())  # others really are observed
    m1, s1 = stage1.mean_log_std(x)
    m2, s2 = stage2.mean_log_std(x)
    torch.testing.assert_close(m2, m1, rtol=0, atol=0)
    torch.testing.assert_close(s2, s1, rtol=0, atol=0)
    torch.testing.assert_close(stage2.value(x), stage1.value(x), rtol=0, atol=0)
    assert float(m1.detach().abs().sum()) > 0


def test_stage2_min_log_std_raises_only_the_low_log_stds_and_keeps_the_mean() -> None:
    stage1 = _trained_stage1()
    with torch.no_grad():
        stage1.log_std.copy_(torch.tensor([[[-2.0, 0.5]], [[-0.5, -3.0]]]))
    stage2 = stage2_from_stage1(stage1, _spec("iatrpo", 2, base=stage1.spec), min_log_std=-1.0)
    x = torch.randn(2, 16, stage1.spec.obs_dim)
    m1, _ = stage1.mean_log_std(x)
    m2, s2 = stage2.mean_log_std(x)
    torch.testing.assert_close(s2, torch.tensor([[[-1.0, 0.5]], [[-0.5, -1.0]]]), rtol=0, atol=0)
    torch.testing.assert_close(m2, m1, rtol=0, atol=0)
    assert stage1.log_std[0, 0, 0].item() == -2.0  # the SA module's own log-std is untouched


def test_stage2_update_leaves_the_frozen_sa_module_unchanged() -> None:
    stage1 = _trained_stage1()
    stage2 = stage2_from_stage1(stage1, _spec("iatrpo", 2, base=stage1.spec))
    assert stage2.base is not None
    before = {k: v.clone() for k, v in stage2.base.state_dict().items()}
    ma_before = {k: v.clone() for k, v in stage2.actor.state_dict().items()}
    opt = torch.optim.Adam(stage2.critic_parameters(), lr=1e-3)
    env = make_batched("R2", 8, seed=1)
    collector = Collector(env, 32, torch.Generator().manual_seed(1))
    for _ in range(2):
        stats = update(stage2, opt, collector.collect(stage2), SETTINGS, np.random.default_rng(1))
    for key, value in stage2.base.state_dict().items():
        torch.testing.assert_close(value, before[key], rtol=0, atol=0, msg=key)
    # ... while the MA module did learn
    assert float(stats["step_fraction"].max()) > 0
    changed = any(not torch.equal(v, ma_before[k]) for k, v in stage2.actor.state_dict().items())
    assert changed
    assert all(not p.requires_grad for p in stage2.base.parameters())
    assert all(m.frozen for m in stage2.base.modules() if isinstance(m, RunningNorm))


def test_matrpo_critic_input_holds_the_others_observations_and_actions() -> None:
    n = 3
    model = ActorCritic(_spec("matrpo", 0, n=n))
    d = model.spec.obs_dim
    obs = torch.arange(n * 2 * d, dtype=torch.float32).reshape(n, 2, d)
    actions = torch.tensor([[[0.1, 0.2]] * 2, [[0.3, 0.4]] * 2, [[0.5, 0.6]] * 2])
    active = torch.tensor([[True, True], [True, False], [True, True]])
    feats = model.critic_features(obs, actions, active)
    assert feats.shape == (n, 2, d + (n - 1) * (d + 2))
    # agent 0 sees agents 1 and 2: their observations, then their actions (agent 1 inactive in env 1)
    torch.testing.assert_close(feats[0, :, :d], obs[0])
    torch.testing.assert_close(feats[0, :, d : 2 * d], obs[1])
    torch.testing.assert_close(feats[0, :, 2 * d : 3 * d], obs[2])
    torch.testing.assert_close(feats[0, 0, 3 * d :], torch.tensor([0.3, 0.4, 0.5, 0.6]))
    torch.testing.assert_close(feats[0, 1, 3 * d :], torch.tensor([0.0, 0.0, 0.5, 0.6]))
    # agent 2 sees agents 0 and 1
    torch.testing.assert_close(feats[2, 0, 3 * d :], torch.tensor([0.1, 0.2, 0.3, 0.4]))
    # and the critic really depends on the others' actions
    v1 = model.value(obs, actions, active)
    v2 = model.value(obs, actions + 0.5, active)
    assert not torch.allclose(v1, v2)


def test_running_norm_ignores_masked_rows() -> None:
    norm = RunningNorm(2, 1)
    x = torch.tensor([[[1.0], [3.0], [100.0]], [[5.0], [5.0], [5.0]]])
    mask = torch.tensor([[True, True, False], [True, True, True]])
    norm.update(x, mask)
    torch.testing.assert_close(norm.mean[:, 0, 0], torch.tensor([2.0, 5.0]), atol=1e-3, rtol=0)
    torch.testing.assert_close(norm.var[0, 0, 0], torch.tensor(1.0), atol=1e-3, rtol=0)


def test_present_only_statistics_skip_the_empty_others_slots() -> None:
    """With ``present_only`` an others slot's columns are normalised over the rows where the
    slot holds a road user: a slot filled in 10 % of the rows gets that road user's mean and
    spread, not the zeros of the empty rows; the own columns and the flag itself use every
    active row, as before."""
    layout = ObservationLayout(2)
    gen = torch.Generator().manual_seed(0)
    obs = torch.zeros(1, 5000, layout.size)
    obs[..., :10] = torch.randn(1, 5000, 10, generator=gen)
    present = torch.rand(1, 5000, generator=gen) < 0.1
    slot = slice(10 + 7, 10 + 14)  # the second others slot
    values = 5.0 + torch.randn(1, 5000, 7, generator=gen)
    values[..., 6] = 1.0
    obs[..., slot] = torch.where(present.unsqueeze(-1), values, torch.zeros(()))
    active = torch.ones(1, 5000, dtype=torch.bool)
    active[:, :100] = False
    means = {}
    for present_only in (False, True):
        spec = build_spec("independent", 0, layout, 1, hidden=(8,), init_log_std=0.0, obs_clip=10.0, normalize=True,
                          present_only=present_only)
        model = ActorCritic(spec)
        model.update_normalizers(obs, None, active)
        norm = model.actor_norm
        assert isinstance(norm, RunningNorm)
        means[present_only] = norm.mean[0, 0]
        if present_only:
            seen = present[0] & active[0]
            assert torch.allclose(norm.mean[0, 0, slot][:6], values[0, seen, :6].mean(0), atol=1e-4)
            assert torch.allclose(norm.var[0, 0, slot][:6], values[0, seen, :6].var(0, unbiased=False), rtol=1e-3)
            assert norm.count[0, 0, slot.start].item() == pytest.approx(int(seen.sum()), abs=1e-3)
    flag, own = slot.stop - 1, slice(0, 10)
    assert 4.5 < means[True][slot.start].item() < 5.5 and means[False][slot.start].item() < 1.0
    assert torch.allclose(means[True][own], means[False][own])
    # normalised: an empty slot is all zero, a present one z-scored, the flags pass as 0 / 1
    z = model.actor_inputs(obs)
    assert torch.all(z[0, ~present[0]][:, 10:] == 0.0)
    assert torch.all(z[0, present[0]][:, flag] == 1.0) and torch.all(z[0, :, 16] == 0.0)
    assert abs(z[0, present[0]][:, slot.start].mean().item()) < 0.1
