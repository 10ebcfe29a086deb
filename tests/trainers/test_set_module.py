"""The set-based multi-agent module (trainers/set_networks.py) inside the models: invariance, masking,
the empty set, the stage-2 start, gradients, the MATRPO set critic, and TRPO with it.

Permutation invariance is exact (``torch.equal``) for the deep-sets max pooling (no summation)
and holds to float tolerance (``assert_close`` at 1e-5) for mean, sum and attention, whose
weighted sums add the elements in slot order.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from simcore.observation import GOAL_DIM, OTHER_DIM, OWN_DIM, PRESENT, ObservationLayout
from simcore.registry import make_batched
from trainers.algorithms import get_algorithm
from trainers.model_spec import AGENT_ELEMENT_DIM, OWN_GOAL_DIM, SLOT_DIM, ModelSettings, ModelSpec
from trainers.models import ActorCritic, stage2_from_stage1
from trainers.networks import StackedMLP
from trainers.rollout import Collector
from trainers.set_networks import AutogradLinearization, SetNetwork, SetNorm
from trainers.update import UpdateSettings, update

UPDATE = UpdateSettings(
    max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=5, backtracks=10, gamma=0.99, lam=0.98,
    entropy_coef=0.0, normalize_advantages=True, vf_iters=2, vf_minibatches=2,
)
KINDS = [("deepsets", "max"), ("deepsets", "mean"), ("deepsets", "sum"), ("attention", "max")]
FIRST = OWN_DIM + GOAL_DIM


def _settings(
    module: str = "deepsets", pool: str = "max", share: bool = False, normalize: bool = True
) -> ModelSettings:
    return ModelSettings(hidden=(16, 16), init_log_std=0.0, obs_clip=10.0, normalize=normalize, ma_module=module,
                         set_hidden=8, set_heads=2, set_pool=pool, share_agents=share)


def _model(algo: str, n: int, k: int, settings: ModelSettings, stage: int = 0) -> ActorCritic:
    algorithm = get_algorithm(algo)
    layout = ObservationLayout(k)
    if stage == 2:
        stage1 = ActorCritic(algorithm.model_spec(1, layout, n, settings))
        return stage2_from_stage1(stage1, algorithm.model_spec(2, layout, n, settings, stage1.spec))
    return ActorCritic(algorithm.model_spec(stage, layout, n, settings))


def _obs(n: int, b: int, k: int, present: torch.Tensor | None = None, seed: int = 0) -> torch.Tensor:
    """Random agent-major observations ``[N, B, D]`` with each slot present where ``present [N, B, K]``."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, b, FIRST + OTHER_DIM * k, generator=g)
    flags = present if present is not None else torch.rand(n, b, k, generator=g) > 0.3
    slots = obs[..., FIRST:].reshape(n, b, k, OTHER_DIM)
    slots[..., PRESENT] = flags.to(obs.dtype)
    slots[..., :PRESENT] *= flags.unsqueeze(-1).to(obs.dtype)  # empty slots all zero, as the env writes them
    return obs


def _warm(model: ActorCritic, obs: torch.Tensor) -> None:
    """Fold ``obs`` into the normalisers and give the zero-initialised heads some weights."""
    model.update_normalizers(obs, None, torch.ones(obs.shape[:2], dtype=torch.bool))
    with torch.no_grad():
        for p in (*model.actor.parameters(), *model.critic.parameters()):
            if not p.any():
                p.copy_(0.3 * torch.randn_like(p))


def _permute_slots(obs: torch.Tensor, order: list[int]) -> torch.Tensor:
    n, b, _ = obs.shape
    slots = obs[..., FIRST:].reshape(n, b, -1, OTHER_DIM)[:, :, order]
    return torch.cat([obs[..., :FIRST], slots.reshape(n, b, -1)], dim=-1)


def test_the_torch_free_constants_match_the_observation_layout() -> None:
    assert OWN_GOAL_DIM == OWN_DIM + GOAL_DIM
    assert SLOT_DIM == OTHER_DIM and PRESENT == SLOT_DIM - 1
    assert AGENT_ELEMENT_DIM == OWN_GOAL_DIM + 2 + 1


@pytest.mark.parametrize(("module", "pool"), KINDS)
def test_the_actor_and_critic_are_invariant_to_the_order_of_the_others(module: str, pool: str) -> None:
    torch.manual_seed(0)
    model = _model("independent", 2, 4, _settings(module, pool))
    obs = _obs(2, 64, 4)
    _warm(model, obs)
    permuted = _permute_slots(obs, [2, 0, 3, 1])
    mean, _ = model.mean_log_std(obs)
    mean_p, _ = model.mean_log_std(permuted)
    value, value_p = model.value(obs), model.value(permuted)
    assert not torch.allclose(mean[:, :1], mean[:, 1:2])  # the inputs matter
    if (module, pool) == ("deepsets", "max"):
        assert torch.equal(mean, mean_p) and torch.equal(value, value_p)
    else:
        torch.testing.assert_close(mean_p, mean, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(value_p, value, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("normalize", [True, False])
@pytest.mark.parametrize(("module", "pool"), KINDS)
def test_an_absent_slot_has_no_effect_whatever_its_values(module: str, pool: str, normalize: bool) -> None:
    torch.manual_seed(1)
    model = _model("independent", 2, 3, _settings(module, pool, normalize=normalize))
    present = torch.ones(2, 32, 3, dtype=torch.bool)
    present[:, :, 1] = False
    obs = _obs(2, 32, 3, present)
    _warm(model, obs)
    stats_before = {k: v.clone() for k, v in model.state_dict().items()}
    garbage = obs.clone()
    cols = slice(FIRST + OTHER_DIM, FIRST + OTHER_DIM + PRESENT)  # slot 1 without its (0) flag
    garbage[..., cols] = 1e6 * torch.randn(2, 32, PRESENT)
    for m in (model.actor_norm, model.critic_norm):  # nor on the statistics
        m.update(garbage, torch.ones(2, 32, dtype=torch.bool))
    after = model.state_dict()
    for key, value in stats_before.items():
        if key.endswith(("mean", "var")):
            torch.testing.assert_close(after[key], value)  # the same rows again: the same statistics
    assert torch.equal(model.mean_log_std(garbage)[0], model.mean_log_std(obs)[0])
    assert torch.equal(model.value(garbage), model.value(obs))
    # and the model acts as if the slot were not there: the same weights with capacity 2
    smaller = _model("independent", 2, 2, _settings(module, pool, normalize=normalize))
    smaller.load_state_dict(model.state_dict())  # no weight depends on the number of slots
    kept = torch.cat([garbage[..., : FIRST + OTHER_DIM], garbage[..., FIRST + 2 * OTHER_DIM :]], dim=-1)
    torch.testing.assert_close(smaller.mean_log_std(kept)[0], model.mean_log_std(garbage)[0], rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(smaller.value(kept), model.value(garbage), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(("module", "pool"), KINDS)
def test_the_empty_set_gives_a_finite_output_and_finite_gradients(module: str, pool: str) -> None:
    torch.manual_seed(2)
    model = _model("independent", 2, 3, _settings(module, pool))
    obs = _obs(2, 16, 3, torch.zeros(2, 16, 3, dtype=torch.bool))
    _warm(model, _obs(2, 16, 3))
    mean, _ = model.mean_log_std(obs)
    value = model.value(obs)
    assert torch.isfinite(mean).all() and torch.isfinite(value).all()
    (mean.sum() + value.sum()).backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    # the empty set's value: the network's output with every pooled vector 0
    net = model.actor
    assert isinstance(net, SetNetwork)
    x = model.actor_norm(obs)
    ctx = x[..., : net.layout.context]
    with torch.no_grad():
        empty = net.rho(torch.cat([ctx, torch.zeros(*ctx.shape[:-1], 8)], dim=-1))
        torch.testing.assert_close(net(x), empty, rtol=0, atol=0)


@pytest.mark.parametrize("module", ["deepsets", "attention"])
def test_stage2_starts_exactly_at_the_stage1_policy_and_value(module: str) -> None:
    torch.manual_seed(3)
    model = _model("iatrpo", 3, 2, _settings(module), stage=2)
    assert isinstance(model.actor, SetNetwork) and isinstance(model.critic, SetNetwork)
    assert model.base is not None and isinstance(model.base.actor, StackedMLP)
    obs = _obs(3, 40, 2)
    model.update_normalizers(obs, None, torch.ones(3, 40, dtype=torch.bool))
    mean, log_std = model.mean_log_std(obs)
    base_mean, base_log_std = model.base.mean_log_std(obs)
    assert torch.equal(mean, base_mean) and torch.equal(log_std, base_log_std)
    assert torch.equal(model.value(obs), model.base.value(obs))


@pytest.mark.parametrize("module", ["deepsets", "attention"])
def test_gradient_flows_into_every_part_of_the_set_module(module: str) -> None:
    torch.manual_seed(4)
    model = _model("independent", 2, 3, _settings(module))
    obs = _obs(2, 32, 3)
    _warm(model, obs)
    mean, _ = model.mean_log_std(obs)
    (mean**2).sum().backward()
    for name, p in model.actor.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("module", ["deepsets", "attention"])
def test_trpo_trains_the_stage2_set_module_from_its_zero_start(module: str) -> None:
    torch.manual_seed(5)
    env = make_batched("R3", 8, seed=5)
    settings = _settings(module)
    model = _model("iatrpo", 3, env.layout.num_others, settings, stage=2)
    before = {k: v.clone() for k, v in model.actor.state_dict().items()}
    opt = torch.optim.Adam(model.critic_parameters(), lr=1e-3)
    collector = Collector(env, 16, torch.Generator().manual_seed(5))
    rng = np.random.default_rng(5)
    for _ in range(2):  # the first step moves the zero output layer, the second reaches the encoder
        stats = update(model, opt, collector.collect(model), UPDATE, rng)
        assert (stats["step_fraction"] > 0).all() and np.isfinite(stats["kl"]).all()
    after = model.actor.state_dict()
    for key, value in before.items():
        assert not torch.equal(after[key], value), key


def test_matrpo_set_critic_reads_the_active_others_actions_and_ignores_the_inactive() -> None:
    torch.manual_seed(6)
    model = _model("matrpo", 3, 2, _settings("deepsets"))
    assert model.spec.central_extra == 2 * AGENT_ELEMENT_DIM
    obs = _obs(3, 20, 2)
    actions = torch.rand(3, 20, 2) * 2 - 1
    active = torch.ones(3, 20, dtype=torch.bool)
    active[2] = False
    model.update_normalizers(obs, actions, active)
    value = model.value(obs, actions, active)
    assert value.shape == (3, 20) and torch.isfinite(value).all()
    moved = actions.clone()
    moved[2] += 0.5  # agent 2 is inactive: its action (and observation) must not count
    moved_obs = obs.clone()
    moved_obs[2, :, :FIRST] += 3.0
    assert torch.equal(model.value(moved_obs, moved, active)[:2], value[:2])
    moved[1] -= 0.5  # agent 1 is active: the others' values see it
    changed = model.value(obs, moved, active)
    assert not torch.allclose(changed[0], value[0]) and not torch.allclose(changed[2], value[2])


def test_matrpo_set_critic_is_invariant_to_the_order_of_the_other_agents() -> None:
    torch.manual_seed(7)
    model = _model("matrpo", 3, 2, _settings("deepsets"))
    obs = _obs(3, 20, 2)
    actions = torch.rand(3, 20, 2)
    active = torch.ones(3, 20, dtype=torch.bool)
    model.update_normalizers(obs, actions, active)
    feats = model.critic_features(obs, actions, active)
    start = feats.shape[-1] - 2 * AGENT_ELEMENT_DIM
    swapped = torch.cat([feats[..., :start], feats[..., start + AGENT_ELEMENT_DIM :],
                         feats[..., start : start + AGENT_ELEMENT_DIM]], dim=-1)
    net, norm = model.critic, model.critic_norm
    assert torch.equal(net(norm(swapped)), net(norm(feats)))


def test_the_set_normaliser_pools_the_slots_columns_over_present_elements() -> None:
    model = _model("independent", 1, 3, _settings("deepsets"))
    obs = _obs(1, 500, 3, seed=8)
    slots = obs[..., FIRST:].reshape(1, 500, 3, OTHER_DIM)
    slots[..., :PRESENT] += 2.0 * slots[..., PRESENT:]  # present values centred on 2: the all-rows mean is not
    model.update_normalizers(obs, None, torch.ones(1, 500, dtype=torch.bool))
    norm = model.actor_norm
    assert isinstance(norm, SetNorm)
    slots = obs[0, :, FIRST:].reshape(-1, OTHER_DIM).double()
    seen = slots[slots[:, PRESENT] > 0.5]
    torch.testing.assert_close(norm.sets[0].mean[0, 0, :PRESENT].double(), seen[:, :PRESENT].mean(0), rtol=1e-4,
                               atol=1e-4)
    torch.testing.assert_close(norm.sets[0].var[0, 0, :PRESENT].double(), seen[:, :PRESENT].var(0, unbiased=False),
                               rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(norm.context.mean[0, 0].double(), obs[0, :, :FIRST].double().mean(0), rtol=1e-4,
                               atol=1e-4)
    z = norm(obs)
    z_slots = z[0, :, FIRST:].reshape(-1, OTHER_DIM)
    assert torch.equal(z_slots[:, PRESENT], slots[:, PRESENT].float())  # the flags pass unchanged
    assert (z_slots[slots[:, PRESENT] < 0.5] == 0).all()  # an empty slot stays 0


def test_autograd_linearization_matches_the_hand_made_one_of_an_mlp() -> None:
    torch.manual_seed(9)
    net = StackedMLP(3, 5, 2, (7, 6))
    x = torch.randn(3, 11, 5)
    hand, auto = net.linearize(x), AutogradLinearization(net, x)
    tangents = [torch.randn_like(p) for p in net.parameters()]
    torch.testing.assert_close(auto.jvp(tangents), hand.jvp(tangents), rtol=1e-5, atol=1e-5)
    u = torch.randn(3, 11, 2)
    for a, h in zip(auto.vjp(u), hand.vjp(u), strict=True):
        torch.testing.assert_close(a, h, rtol=1e-5, atol=1e-5)


def test_an_old_spec_without_the_set_fields_is_the_mlp() -> None:
    spec = _model("independent", 2, 1, ModelSettings(hidden=(8,), init_log_std=0.0, obs_clip=10.0,
                                                     normalize=True)).spec
    data = spec.to_dict()
    for key in ("ma_module", "set_hidden", "set_heads", "set_pool", "share_agents"):
        data.pop(key)
    old = ModelSpec.from_dict(data)
    assert old == spec and old.ma_module == "mlp" and not old.share_agents
    assert isinstance(ActorCritic(old).actor, StackedMLP)


def test_bad_spec_values_are_named() -> None:
    spec = _model("independent", 2, 1, _settings()).spec
    with pytest.raises(ValueError, match="ma_module"):
        ModelSpec.from_dict({**spec.to_dict(), "ma_module": "transformer"})
    with pytest.raises(ValueError, match="set_pool"):
        ModelSpec.from_dict({**spec.to_dict(), "set_pool": "median"})
    with pytest.raises(ValueError, match="set_heads"):
        ModelSpec.from_dict({**spec.to_dict(), "ma_module": "attention", "set_hidden": 6, "set_heads": 4})
