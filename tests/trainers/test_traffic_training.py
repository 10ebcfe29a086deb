"""Training in background traffic: the tuned traffic configs, ``iamarl train --traffic``, and exact resume
with the traffic's own state in the checkpoint."""

from __future__ import annotations

from pathlib import Path

import pytest

from simcore.config import ConfigError
from simcore.registry import make_batched
from trainers.api import CONFIG_DIR, resolve_config, traffic_config_file, train
from trainers.runfolder import final_model_path, read_config

# the traffic configs' curriculum is left out: these tests train the run's own level only
TINY = {"traffic_curriculum": [], "curriculum_iterations": [],
        "stage1_iterations": 2, "stage2_iterations": 3, "checkpoint_every": 1, "num_envs": 4, "rollout_steps": 32,
        "tensorboard": False, "hidden": [16]}


@pytest.mark.parametrize("env", ["C2", "C2-fixed"])
@pytest.mark.parametrize("algo", ["iatrpo", "matrpo"])
def test_every_traffic_config_trains_cars_that_see_the_traffic(env: str, algo: str) -> None:
    cfg = resolve_config(env, algo, 0, None, traffic_config_file(env, algo))
    assert cfg.env_config["traffic"] == "medium" and cfg.env_config["observe_traffic"] is True
    world = make_batched(env, 2, seed=0, **cfg.env_config)
    assert world.observe_entities and world.layout.num_others == 4
    # the solo stage keeps the layout (its traffic slots stay empty), so stage 1's policy fits stage 2's input
    solo = make_batched(env, 2, solo=True, seed=0, **cfg.env_config)
    assert solo.layout.num_others == 4 and solo.obs.shape[-1] == world.obs.shape[-1]
    solo.reset(seed=0)
    assert not solo.entities.mask.any()


def test_an_env_without_a_traffic_config_is_a_named_error() -> None:
    with pytest.raises(ConfigError, match=r"no tuned traffic config for R2 x iatrpo"):
        traffic_config_file("R2", "iatrpo")
    assert sorted(p.name for p in CONFIG_DIR.glob("*-traffic-*.toml")) == [
        "C2-fixed-traffic-iatrpo.toml", "C2-fixed-traffic-matrpo.toml", "C2-fixed-traffic-teacher-iatrpo.toml",
        "C2-traffic-iatrpo.toml", "C2-traffic-matrpo.toml", "C2-traffic-teacher-iatrpo.toml"]


def test_a_run_in_traffic_resumes_bit_identically(tmp_path: Path) -> None:
    config = traffic_config_file("C2-fixed", "iatrpo")
    whole = train("C2-fixed", "iatrpo", 0, tmp_path / "whole", TINY, progress=False, config_file=config)
    parts = tmp_path / "parts"
    train("C2-fixed", "iatrpo", 0, parts, TINY, progress=False, config_file=config, stop_after=4)  # inside stage 2
    train("C2-fixed", "iatrpo", 0, parts, TINY, progress=False, config_file=config)
    assert final_model_path(parts).read_bytes() == final_model_path(whole).read_bytes()
    assert read_config(parts).env_config["traffic"] == "medium"


def test_the_traffic_flag_picks_the_traffic_config_and_level(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from iamarl.cli import main

    monkeypatch.chdir(tmp_path)
    argv = ["train", "--env", "C2-fixed", "--algo", "matrpo", "--traffic", "light", "--no-progress",
            "--set", "iterations=1", "--set", "num_envs=2", "--set", "rollout_steps=8", "--set", "tensorboard=false"]
    assert main(argv) == 0
    cfg = read_config(tmp_path / "runs" / "C2-fixed-traffic-matrpo-s0")
    assert cfg.env_config["traffic"] == "light" and cfg.env_config["num_observed_others"] == 4


def test_stage2_can_continue_a_finished_run_in_traffic(tmp_path: Path) -> None:
    import torch

    from trainers.checkpoints import load_model_file
    from trainers.runfolder import RunError

    config = traffic_config_file("C2-fixed", "iatrpo")
    empty = train("C2-fixed", "iatrpo", 0, tmp_path / "none", {**TINY, "env_config": {"traffic": "none"}},
                  progress=False, config_file=config)
    same = train("C2-fixed", "iatrpo", 1, tmp_path / "same", {**TINY, "stage2_iterations": 0,
                 "stage2_init": str(empty)}, progress=False, config_file=config)
    first, _ = load_model_file(final_model_path(empty))
    second, _ = load_model_file(final_model_path(same))  # no iteration: exactly the model it continued
    assert all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), second.state_dict().values(),
                                                   strict=True))
    assert not (tmp_path / "same" / "stage1").exists()  # its stage 1 is the continued run's
    on = train("C2-fixed", "iatrpo", 1, tmp_path / "on", {**TINY, "stage2_init": str(empty)}, progress=False,
               config_file=config)
    assert final_model_path(on).read_bytes() != final_model_path(empty).read_bytes()
    # a run that took its stage 1 elsewhere (stage1_dir, or stage2_init again) lends that stage 1 on
    borrowed = train("C2-fixed", "iatrpo", 3, tmp_path / "borrowed", {**TINY, "stage1_dir": str(empty)},
                     progress=False, config_file=config)
    for init in (borrowed, same):
        train("C2-fixed", "iatrpo", 4, tmp_path / f"from-{init.name}", {**TINY, "stage2_init": str(init)},
              progress=False, config_file=config)
    plain = train("C2-fixed", "iatrpo", 0, tmp_path / "plain", TINY, progress=False)  # K = 1: another layout
    with pytest.raises(RunError, match=r"stage2_init: the model in .* differs from this run's in \[.*obs_dim"):
        train("C2-fixed", "iatrpo", 2, tmp_path / "bad", {**TINY, "stage2_init": str(plain)}, progress=False,
              config_file=config)
    with pytest.raises(ConfigError, match=r"'stage2_init' is for a curriculum's stage 2; matrpo has one phase"):
        train("C2-fixed", "matrpo", 0, tmp_path / "m", {**TINY, "stage2_init": str(empty)}, progress=False)
    with pytest.raises(ConfigError, match=r"'schedule\.stage2_init' and 'stage1_dir' exclude each other"):
        resolve_config("C2-fixed", "iatrpo", 0, {"stage2_init": str(empty), "stage1_dir": str(empty)})
