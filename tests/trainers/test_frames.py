"""Agent frames (trainers/frames.py): the transforms against the real observation layout, the
symmetric model they make, and the config's checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from simcore.kinematics import HEADING, W, X, Y
from simcore.observation import ObservationLayout, assemble_observations
from simcore.registry import make_batched
from trainers.algorithms import get_algorithm
from trainers.api import CONFIG_DIR, config_file_parts, resolve_config
from trainers.config import build_config
from trainers.frames import FRAMES, frame_transform, is_identity
from trainers.model_spec import ModelSpec, ResizeError
from trainers.models import ActorCritic
from trainers.policy import load_run
from trainers.runfolder import read_config

LAYOUT = ObservationLayout(num_others=1)


def _observe(state: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Noise-free observations of two agents that see each other: ``[2, D]``."""
    out = np.zeros((1, 2, LAYOUT.size))
    visible = np.ones((1, 2, 2), bool)
    zeros = np.zeros((1, 2, 5)), np.zeros((1, 2 * LAYOUT.num_others, 5))
    assemble_observations(out, state[None].copy(), goals[None].copy(), visible, LAYOUT, *zeros)
    return out[0]


def _moved(state: np.ndarray, goals: np.ndarray, name: str, centre: tuple[float, float]) -> tuple[np.ndarray, ...]:
    """The world moved by the frame's map (positions, headings, w), the two agents swapped."""
    s, g = state[::-1].copy(), goals[::-1].copy()
    cx, cy = centre
    if name == "mirror-y":
        s[:, Y], g[:, 1], s[:, HEADING], s[:, W] = 2 * cy - s[:, Y], 2 * cy - g[:, 1], -s[:, HEADING], -s[:, W]
    elif name == "mirror-x":
        s[:, X], g[:, 0], s[:, HEADING], s[:, W] = 2 * cx - s[:, X], 2 * cx - g[:, 0], np.pi - s[:, HEADING], -s[:, W]
    elif name == "rotate-180":
        s[:, X], s[:, Y], s[:, HEADING] = 2 * cx - s[:, X], 2 * cy - s[:, Y], s[:, HEADING] + np.pi
        g = 2 * np.asarray(centre) - g
    return s, g


@pytest.mark.parametrize("name", FRAMES)
def test_a_frame_maps_an_agents_observation_onto_the_other_agents_in_the_moved_world(name: str) -> None:
    rng = np.random.default_rng(3)
    centre = (0.7, 1.5)
    state = rng.uniform(-2, 2, (2, 5))
    goals = rng.uniform(-2, 2, (2, 2))
    t = frame_transform(name, centre, LAYOUT.size)
    seen = _observe(state, goals)
    moved = _observe(*_moved(state, goals, name, centre))
    np.testing.assert_allclose(seen[1] * t.obs_sign + t.obs_offset, moved[0], atol=1e-12)
    np.testing.assert_allclose(seen[0] * t.obs_sign + t.obs_offset, moved[1], atol=1e-12)
    twice = (seen * t.obs_sign + t.obs_offset) * t.obs_sign + t.obs_offset
    np.testing.assert_allclose(twice, seen, atol=1e-12)  # its own inverse


def _shared_model(frames: tuple[str, ...], residual_base: bool = False) -> ActorCritic:
    spec = ModelSpec(num_agents=2, obs_dim=LAYOUT.size, actor_cols=tuple(range(LAYOUT.size)),
                     critic_cols=tuple(range(LAYOUT.size)), share_agents=True, agent_frames=frames,
                     frame_centre=(0.0, 1.5), hidden=(16,))
    if residual_base:
        spec = ModelSpec(num_agents=2, obs_dim=LAYOUT.size, actor_cols=tuple(range(LAYOUT.size)),
                         critic_cols=tuple(range(LAYOUT.size)), share_agents=True, agent_frames=frames,
                         frame_centre=(0.0, 1.5), hidden=(16,), residual=True, base=spec)
    torch.manual_seed(0)
    model = ActorCritic(spec)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.3 * torch.randn_like(p))  # residual heads start at zero: make them act
    return model


@pytest.mark.parametrize("residual_base", [False, True])
def test_a_shared_mirrored_model_acts_the_same_in_the_mirrored_world(residual_base: bool) -> None:
    model = _shared_model(("identity", "mirror-y"), residual_base)
    rng = np.random.default_rng(0)
    state = rng.uniform(-2, 2, (2, 5))
    goals = rng.uniform(-2, 2, (2, 2))
    seen = torch.tensor(_observe(state, goals), dtype=torch.float32)
    moved = torch.tensor(_observe(*_moved(state, goals, "mirror-y", (0.0, 1.5))), dtype=torch.float32)
    with torch.no_grad():
        mean, _ = model.mean_log_std(seen[:, None])
        mean_moved, _ = model.mean_log_std(moved[:, None])
        value, value_moved = model.value(seen[:, None]), model.value(moved[:, None])
    sign = torch.tensor([1.0, -1.0])
    torch.testing.assert_close(mean_moved[0, 0], mean[1, 0] * sign)  # the bottom car does what the top car did,
    torch.testing.assert_close(mean_moved[1, 0], mean[0, 0] * sign)  # steering mirrored
    torch.testing.assert_close(value_moved[0], value[1])
    assert not torch.allclose(mean[0, 0], mean[1, 0] * sign)  # (a real test: the two cars' views differ)


def test_identity_frames_change_no_bit() -> None:
    plain, framed = _shared_model(()), _shared_model(("identity", "identity"))
    obs = torch.randn(2, 5, LAYOUT.size)
    assert torch.equal(plain.mean_log_std(obs)[0], framed.mean_log_std(obs)[0])
    assert not framed.spec.framed


def test_frames_travel_with_the_spec_and_only_where_set() -> None:
    model = _shared_model(("identity", "mirror-y"))
    data = model.spec.to_dict()
    assert ModelSpec.from_dict(data) == model.spec
    assert "agent_frames" not in _shared_model(()).spec.to_dict()  # old files keep their bytes
    single = model.spec.single_agent(1)
    assert single.agent_frames == ("mirror-y",) and single.num_agents == 1
    with pytest.raises(ResizeError, match="agent frames"):
        model.spec.for_agents(3, 2)
    with pytest.raises(ValueError, match="one frame per agent"):
        ModelSpec(num_agents=2, obs_dim=LAYOUT.size, actor_cols=(0,), critic_cols=(0,), agent_frames=("mirror-y",))


def test_the_config_names_a_bad_frame() -> None:
    with pytest.raises(ConfigError, match=r"agent_frames.*choose each of"):
        build_config({"env": "C2-fixed", "algo": "iatrpo", "agent_frames": ["identity", "flip"]})
    with pytest.raises(ConfigError, match=r"agent_frames.*one frame per agent"):
        build_config({"env": "C2-fixed", "algo": "iatrpo", "agent_frames": ["mirror-y"]})
    with pytest.raises(ConfigError, match="frame_centre"):
        build_config({"env": "C2-fixed", "algo": "iatrpo", "agent_frames": ["identity", "mirror-y"],
                      "frame_centre": [1.5]})
    cfg = build_config({"env": "C2-fixed", "algo": "iatrpo", "agent_frames": ["identity", "mirror-y"],
                        "frame_centre": [0.0, 1.5], "share_agents": True})
    assert cfg.agent_frames == ("identity", "mirror-y")


TINY = ["--no-progress", "--set", "num_envs=4", "--set", "rollout_steps=8", "--set", "stage1_iterations=2",
        "--set", "stage2_iterations=2", "--set", "hidden=[16]", "--set", "tensorboard=false"]


def test_the_symmetric_flag_trains_one_mirrored_policy_whose_cars_act_as_mirror_images(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from iamarl.cli import main

    run_dir = tmp_path / "sym"
    assert main(["train", "--env", "C2-fixed", "--algo", "iatrpo", "--symmetric", "--seed", "1",
                 "--run-dir", str(run_dir), *TINY]) == 0
    cfg = read_config(run_dir)
    assert cfg.share_agents and cfg.agent_frames == ("identity", "mirror-y")
    assert get_algorithm("iatrpo").label(cfg) == "iatrpo+symmetric"
    run = load_run(run_dir)
    rng = np.random.default_rng(1)
    state, goals = rng.uniform(0, 3, (2, 5)), rng.uniform(0, 3, (2, 2))
    seen = _observe(state, goals)
    moved = _observe(*_moved(state, goals, "mirror-y", (0.0, 1.5)))
    bottom, top = run.policies
    mirrored = np.array([1.0, -1.0])
    np.testing.assert_allclose(bottom.act(moved[None, 0], sa_only=False), top.act(seen[None, 1]) * mirrored,
                               atol=1e-6)
    np.testing.assert_allclose(top.act(moved[None, 1]), bottom.act(seen[None, 0]) * mirrored, atol=1e-6)

    assert main(["train", "--env", "C2-fixed", "--algo", "matrpo", "--symmetric", "--run-dir", str(tmp_path / "m"),
                 *TINY]) == 2
    assert "no tuned symmetric config for C2-fixed x matrpo" in capsys.readouterr().err
    assert main(["train", "--env", "C2-fixed", "--algo", "iatrpo", "--symmetric", "--traffic", "light",
                 "--run-dir", str(tmp_path / "p"), *TINY]) == 2
    assert "--symmetric and --traffic are separate tuned configs" in capsys.readouterr().err
    assert main(["train", "--env", "R4", "--algo", "iatrpo", "--symmetric", "--partners",
                 "--run-dir", str(tmp_path / "q"), *TINY]) == 2
    assert "no tuned symmetric-partners config for R4 x iatrpo" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*-symmetric-iatrpo.toml")), ids=lambda p: p.name)
@pytest.mark.parametrize("solo", [False, True])
def test_each_symmetric_config_maps_its_envs_starts_onto_themselves(path: Path, solo: bool) -> None:
    """The frames of a tuned symmetric config map each framed agent's start observations onto
    agent 0's, in distribution (20 000 noisy starts; means and stds of every column)."""
    env_name, _, algo = config_file_parts(path)
    cfg = resolve_config(env_name, algo, 0, None, path)
    env = make_batched(cfg.env, 20000, solo=solo, seed=0, **cfg.env_config)
    obs, _ = env.reset(seed=0)
    reference = obs[:, 0]
    for agent, name in enumerate(cfg.agent_frames):
        if name == "identity":
            continue
        t = frame_transform(name, (cfg.frame_centre[0], cfg.frame_centre[1]), obs.shape[-1])
        framed = obs[:, agent] * t.obs_sign + t.obs_offset
        np.testing.assert_allclose(framed.mean(0), reference.mean(0), atol=0.03)
        np.testing.assert_allclose(framed.std(0), reference.std(0), atol=0.03)
    assert cfg.share_agents and not is_identity(cfg.agent_frames)
