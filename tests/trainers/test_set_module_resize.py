"""Shared weights (``share_agents``) and resizing a set model to other numbers of agents and others;
model files, run folders and the config's named errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from simcore.observation import OTHER_DIM, PRESENT, ObservationLayout
from simcore.registry import make_batched
from tests.trainers.test_set_module import FIRST, UPDATE, _model, _obs, _settings, _warm
from trainers.api import train
from trainers.checkpoints import atomic_torch_save, load_model_file, model_payload
from trainers.config import build_config
from trainers.model_spec import ResizeError
from trainers.models import ActorCritic
from trainers.policy import load_run
from trainers.rollout import Collector
from trainers.update import update


def _grow(obs: torch.Tensor, agents: int, slots: int) -> torch.Tensor:
    """``obs [N, B, D]`` with ``slots`` empty others slots appended and ``agents`` more agents (random rows)."""
    n, b, _ = obs.shape
    wider = torch.cat([obs, torch.zeros(n, b, OTHER_DIM * slots)], dim=-1)
    extra = _obs(agents, b, (wider.shape[-1] - FIRST) // OTHER_DIM, seed=99)
    return torch.cat([wider, extra], dim=0)


@pytest.mark.parametrize("module", ["deepsets", "attention"])
def test_a_shared_set_model_resized_acts_the_same_for_agents_who_see_the_same_others(module: str) -> None:
    torch.manual_seed(10)
    model = _model("independent", 3, 2, _settings(module, share=True))
    assert model.log_std.shape[0] == 1 and all(p.shape[0] == 1 for p in model.parameters())
    obs = _obs(3, 30, 2)
    _warm(model, obs)
    big = model.for_agents(5, 4)
    assert big.spec.num_agents == 5 and big.spec.obs_dim == FIRST + 4 * OTHER_DIM
    grown = _grow(obs, 2, 2)
    mean, _ = model.mean_log_std(obs)
    big_mean, _ = big.mean_log_std(grown)
    assert big_mean.shape == (5, 30, 2)
    torch.testing.assert_close(big_mean[:3], mean, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(big.value(grown)[:3], model.value(obs), rtol=1e-6, atol=1e-6)
    if module == "deepsets":  # max pooling: bit for bit
        assert torch.equal(big_mean[:3], mean)


def test_a_shared_matrpo_set_critic_resized_ignores_an_inactive_new_agent() -> None:
    torch.manual_seed(11)
    model = _model("matrpo", 3, 2, _settings("deepsets", share=True))
    obs, actions = _obs(3, 12, 2), torch.rand(3, 12, 2)
    active = torch.ones(3, 12, dtype=torch.bool)
    model.update_normalizers(obs, actions, active)
    big = model.for_agents(4, 3)
    grown = _grow(obs, 1, 1)
    big_active = torch.cat([active, torch.zeros(1, 12, dtype=torch.bool)])
    big_actions = torch.cat([actions, torch.rand(1, 12, 2)])
    torch.testing.assert_close(big.value(grown, big_actions, big_active)[:3], model.value(obs, actions, active),
                               rtol=0, atol=0)


def test_resizing_a_fixed_size_or_per_agent_model_is_a_named_error() -> None:
    mlp = _model("independent", 3, 2, _settings("mlp", share=True))
    with pytest.raises(ResizeError, match="'mlp' module reads a fixed number of others"):
        mlp.for_agents(4, 3)
    per_agent = _model("independent", 3, 2, _settings("deepsets"))
    with pytest.raises(ResizeError, match="share_agents"):
        per_agent.for_agents(4, 3)
    stage1 = _model("iatrpo", 3, 2, _settings("mlp", share=True), stage=1)  # reads no others: resizable
    assert stage1.for_agents(5, 4).spec.obs_dim == FIRST + 4 * OTHER_DIM
    shared = _model("independent", 3, 2, _settings("deepsets", share=True))
    with pytest.raises(ResizeError, match="num_agents"):
        shared.for_agents(0, 2)
    with pytest.raises(ResizeError, match="num_others >= 1"):
        shared.for_agents(3, 0)
    with pytest.raises(ResizeError, match="centralised critic needs num_agents >= 2"):
        _model("matrpo", 3, 2, _settings("deepsets", share=True)).for_agents(1, 2)


def test_a_shared_stage2_needs_a_shared_stage1() -> None:
    with pytest.raises(ResizeError, match="stage 1 trained with share_agents"):
        from trainers.algorithms import get_algorithm
        from trainers.models import stage2_from_stage1

        iatrpo, layout = get_algorithm("iatrpo"), ObservationLayout(2)
        stage1 = ActorCritic(iatrpo.model_spec(1, layout, 3, _settings("mlp")))
        stage2_from_stage1(stage1, iatrpo.model_spec(2, layout, 3, _settings("deepsets", share=True), stage1.spec))


def test_shared_weights_take_one_trpo_step_on_every_agents_samples() -> None:
    torch.manual_seed(12)
    env = make_batched("R3", 8, seed=12)
    model = _model("iatrpo", 3, env.layout.num_others, _settings("attention", share=True), stage=2)
    assert model.base is not None and model.base.log_std.shape[0] == 1
    opt = torch.optim.Adam(model.critic_parameters(), lr=1e-3)
    collector = Collector(env, 16, torch.Generator().manual_seed(12))
    stats = update(model, opt, collector.collect(model), UPDATE, np.random.default_rng(12))
    assert stats["kl"].shape == (3,) and len(set(stats["kl"].tolist())) == 1  # one policy, one KL
    assert 0 < stats["kl"][0] <= UPDATE.max_kl
    assert model.actor_norm.context.count[0, 0, 0] > 8 * 16  # the normaliser pooled all agents' rows


def test_model_file_round_trip_of_a_set_model(tmp_path: Path) -> None:
    torch.manual_seed(13)
    model = _model("iatrpo", 3, 2, _settings("attention", share=True), stage=2)
    obs = _obs(3, 10, 2)
    _warm(model, obs)
    path = tmp_path / "model.pt"
    atomic_torch_save(model_payload(model, {"stage": 2}), path)
    loaded, meta = load_model_file(path)
    assert meta["stage"] == 2 and loaded.spec == model.spec
    assert torch.equal(loaded.mean_log_std(obs)[0], model.mean_log_std(obs)[0])
    assert torch.equal(loaded.value(obs), model.value(obs))


def _tiny_run(tmp_path: Path, module: str, share: bool) -> Path:
    overrides = {"num_envs": 4, "rollout_steps": 8, "stage1_iterations": 1, "stage2_iterations": 1,
                 "hidden": [8], "set_hidden": 8, "set_heads": 2, "vf_minibatches": 2, "tensorboard": False,
                 "ma_module": module, "share_agents": share, "env_config": {"max_steps": 10}}
    return train("R3", "iatrpo", 0, tmp_path / f"{module}-{share}", overrides, progress=False)


def test_load_run_rebuilds_a_shared_set_run_for_more_agents_and_names_the_error_otherwise(tmp_path: Path) -> None:
    run = _tiny_run(tmp_path, "deepsets", True)
    same = load_run(run)
    bigger = load_run(run, num_agents=5, num_others=4)
    assert len(bigger.policies) == 5 and bigger.policies[4].agent_name == "agent4"
    assert [p.agent_name for p in bigger.policies[:3]] == [p.agent_name for p in same.policies]
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(6, same.policies[0].obs_dim)).astype(np.float32)
    flags = obs[:, FIRST + PRESENT :: OTHER_DIM]
    flags[...] = 1.0
    grown = np.concatenate([obs, np.zeros((6, 2 * OTHER_DIM), np.float32)], axis=1)
    for i in range(3):
        np.testing.assert_array_equal(bigger.policies[i].act(grown), same.policies[i].act(obs))
    np.testing.assert_array_equal(bigger.policies[4].act(grown), bigger.policies[0].act(grown))  # one policy
    mlp = _tiny_run(tmp_path, "mlp", False)
    with pytest.raises(ResizeError, match="cannot be loaded for 4 agents and 3 others"):
        load_run(mlp, num_agents=4, num_others=3)


@pytest.mark.parametrize(
    ("overrides", "named"),
    [
        ({"ma_module": "transformer"}, "model.ma_module"),
        ({"set_pool": "median"}, "model.set_pool"),
        ({"set_hidden": 0}, "model.set_hidden"),
        ({"set_heads": 0}, "model.set_heads"),
        ({"ma_module": "attention", "set_hidden": 10, "set_heads": 4}, "model.set_heads"),
        ({"share_agents": "yes"}, "model.share_agents"),
    ],
)
def test_bad_set_module_config_values_are_named(overrides: dict[str, object], named: str) -> None:
    with pytest.raises(ConfigError, match=named.replace(".", r"\.")):
        build_config({"env": "R3", **overrides})


def test_the_default_config_is_the_papers_mlp() -> None:
    cfg = build_config({"env": "R3"})
    assert (cfg.ma_module, cfg.share_agents) == ("mlp", False)
    sectioned = build_config({"env": "R3", "model": {"ma_module": "deepsets", "set_pool": "mean"}})
    assert (sectioned.ma_module, sectioned.set_pool) == ("deepsets", "mean")


@pytest.mark.parametrize("share", [False, True])
def test_each_agents_policy_of_a_matrpo_set_model_is_its_slice_of_the_stack(share: bool) -> None:
    from trainers.policy import AgentPolicy

    torch.manual_seed(14)
    model = _model("matrpo", 3, 2, _settings("attention", share=share))
    obs = _obs(3, 9, 2)
    model.update_normalizers(obs, torch.rand(3, 9, 2), torch.ones(3, 9, dtype=torch.bool))
    with torch.no_grad():
        mean, _ = model.mean_log_std(obs)
    for i in range(3):
        policy = AgentPolicy(model, i, f"a{i}", "matrpo")
        np.testing.assert_allclose(policy.act(obs[i].numpy()), mean[i].clamp(-1, 1).numpy(), rtol=1e-6, atol=1e-6)
