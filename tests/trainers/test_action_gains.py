"""Per-episode action gains (trainers.action_gains): what the env receives, per-episode draws, seeding, resume."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from simcore.registry import make_batched
from trainers.action_gains import ActionGains, gain_generator
from trainers.algorithms import get_algorithm
from trainers.api import train
from trainers.config import build_config
from trainers.models import ActorCritic, build_spec
from trainers.rollout import Collector
from trainers.runfolder import TIMING_COLUMNS

STEPS, ENVS, SPREAD = 120, 12, 0.3
TINY = {"num_envs": 8, "rollout_steps": 8, "stage1_iterations": 2, "stage2_iterations": 4, "hidden": [16, 16],
        "vf_iters": 2, "vf_minibatches": 2, "checkpoint_every": 1, "critic_thread": False}


def _model() -> ActorCritic:
    torch.manual_seed(0)
    env = make_batched("C2-fixed", 1, seed=0)
    return ActorCritic(build_spec("matrpo", 1, env.layout, env.num_agents, hidden=(16, 16), init_log_std=0.0,
                                  obs_clip=10.0, normalize=True))


class _Recorder:
    """Wraps a batched env and keeps every command batch it is stepped with."""

    def __init__(self, env: Any) -> None:
        self.env, self.sent = env, []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def step(self, commands: np.ndarray) -> Any:
        self.sent.append(np.array(commands))
        return self.env.step(commands)


def _collector(gains: ActionGains | None) -> tuple[Collector, _Recorder]:
    env = _Recorder(make_batched("C2-fixed", ENVS, seed=3))
    return Collector(env, STEPS, torch.Generator().manual_seed(5), gains=gains), env  # type: ignore[arg-type]


def _gains(seed: int = 1) -> ActionGains:
    return ActionGains(ENVS, 2, SPREAD, gain_generator(seed, 2))


def test_the_env_gets_each_clipped_command_times_its_episodes_gains_and_the_buffer_keeps_the_sample() -> None:
    model = _model()
    plain, plain_env = _collector(None)
    gains = _gains()
    scaled, scaled_env = _collector(gains)
    first = gains.gains
    assert ((first >= 1 - SPREAD) & (first <= 1 + SPREAD)).all() and len(np.unique(first)) == first.size
    buf = scaled.collect(model)
    # the policy's draws are the same with and without gains: the first step's samples agree exactly
    plain_buf = plain.collect(model)
    torch.testing.assert_close(buf.actions[0], plain_buf.actions[0], rtol=0, atol=0)
    done = buf.done.numpy()
    assert done[:-1].sum() > 0  # episodes ended inside the rollout (and drew new gains)
    reference = _gains()  # the same stream, redrawn by hand where the buffer says an episode ended
    for t in range(STEPS):
        expected = buf.actions[t].clamp(-1.0, 1.0).numpy().astype(np.float64) * reference.gains
        np.testing.assert_array_equal(scaled_env.sent[t], expected)
        if done[t].any():
            before = reference.gains.copy()
            reference.new_episodes(np.flatnonzero(done[t]))
            assert np.array_equal(reference.gains[~done[t]], before[~done[t]])  # only new episodes redraw
    np.testing.assert_array_equal(gains.gains, reference.gains)
    assert not np.array_equal(np.stack(plain_env.sent[1:]), np.stack(scaled_env.sent[1:]))


def test_gains_are_seeded_and_resume_exactly_from_the_collectors_state() -> None:
    model = _model()
    assert np.array_equal(_gains(4).gains, _gains(4).gains)
    assert not np.array_equal(_gains(4).gains, _gains(5).gains)
    first, _ = _collector(_gains())
    first.collect(model)
    state = first.state_dict()
    after = first.collect(model)
    restored, _ = _collector(_gains(9))  # another seed: the state must overwrite it
    restored.load_state_dict(state)
    np.testing.assert_array_equal(restored.collect(model).obs.numpy(), after.obs.numpy())
    plain, _ = _collector(None)
    plain.collect(model)
    with pytest.raises(ValueError, match=r"stage2_action_gain_spread = 0\.3"):
        _collector(_gains())[0].load_state_dict(plain.state_dict())


def _metrics(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


def test_a_run_with_gains_trains_its_stage_2_with_them_and_resumes_bit_identically(tmp_path: Path) -> None:
    cfg = {**TINY, "stage2_action_gain_spread": SPREAD}
    train("C2-fixed", "iatrpo", 8, tmp_path / "full", cfg, progress=False)
    train("C2-fixed", "iatrpo", 8, tmp_path / "part", cfg, progress=False, stop_after=4)
    train("C2-fixed", "iatrpo", 8, tmp_path / "part", cfg, progress=False)
    full = _metrics(tmp_path / "full" / "metrics.csv")
    assert full == _metrics(tmp_path / "part" / "metrics.csv")
    train("C2-fixed", "iatrpo", 8, tmp_path / "plain", TINY, progress=False)
    plain = _metrics(tmp_path / "plain" / "metrics.csv")
    stage = [row["stage"] for row in full]
    first_stage2 = stage.index("2")
    assert full[:first_stage2] == plain[:first_stage2]  # stage 1 (solo) has no gains
    assert full[first_stage2:] != plain[first_stage2:]
    assert get_algorithm("iatrpo").label(build_config(cfg)) == "iatrpo+action-gains"


@pytest.mark.parametrize("spread", [-0.1, 1.0])
def test_a_spread_outside_zero_to_one_is_a_named_error(spread: float) -> None:
    with pytest.raises(ConfigError, match="stage2_action_gain_spread"):
        build_config({"stage2_action_gain_spread": spread})
    with pytest.raises(ValueError, match="stage2_action_gain_spread"):
        ActionGains(4, 2, spread, gain_generator(0, 2))


def test_only_iatrpos_stage_2_takes_gains() -> None:
    with pytest.raises(ConfigError, match="stage2_action_gain_spread"):
        get_algorithm("matrpo").phases(build_config({"algo": "matrpo", "stage2_action_gain_spread": 0.2}),
                                       Path("run"))
