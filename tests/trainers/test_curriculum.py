"""The traffic curriculum: phases through traffic_curriculum's levels before the run's own level,
each continuing the model of the one before, resumable, for every algorithm, and its bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from trainers.algorithms import get_algorithm
from trainers.api import resolve_config, traffic_config_file, train
from trainers.checkpoints import load_training_checkpoint
from trainers.runfolder import final_model_path, is_done, metrics_path

TINY = {"stage1_iterations": 2, "stage2_iterations": 2, "iterations": 2, "checkpoint_every": 1, "num_envs": 4,
        "rollout_steps": 16, "tensorboard": False, "hidden": [16], "critic_thread": False,
        "traffic_curriculum": ["none", "light", "medium"], "curriculum_iterations": [2, 3, 4]}


def _metrics(run: Path) -> list[list[str]]:
    lines = metrics_path(run).read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name not in {"samples_per_s", "iteration_time", "wall_time"}]
    return [[row.split(",")[i] for i in keep] for row in lines]


def test_the_levels_before_the_runs_own_are_trained_first() -> None:
    config = traffic_config_file("C2-fixed", "iatrpo")
    cfg = resolve_config("C2-fixed", "iatrpo", 0, {**TINY, "env_config": {"traffic": "medium"}}, config)
    assert cfg.curriculum == (("none", 2), ("light", 3))  # medium itself is the run's own level
    phases = get_algorithm("iatrpo").phases(cfg, Path("run"))
    assert [(p.stage, p.directory.as_posix(), p.iterations, p.offset) for p in phases] == [
        (1, "run/stage1", 2, 0), (2, "run/curriculum/1-none", 2, 2), (2, "run/curriculum/2-light", 3, 4),
        (2, "run", 2, 7)]
    assert [p.on_previous for p in phases] == [False, True, False, False]
    assert [p.continues for p in phases] == [False, False, True, True]
    heavy = resolve_config("C2-fixed", "iatrpo", 0, {**TINY, "env_config": {"traffic": "heavy"}}, config)
    assert heavy.curriculum == (("none", 2), ("light", 3), ("medium", 4))  # not in the list: all of it


def test_an_iatrpo_curriculum_continues_one_model_and_resumes_exactly(tmp_path: Path) -> None:
    config = traffic_config_file("C2-fixed", "iatrpo")
    overrides = {**TINY, "env_config": {"traffic": "medium"}}
    whole = train("C2-fixed", "iatrpo", 0, tmp_path / "whole", overrides, progress=False, config_file=config)
    for phase in ("stage1", "curriculum/1-none", "curriculum/2-light"):
        assert is_done(whole / phase)
    rows = _metrics(whole)
    assert [int(r[0]) for r in rows[1:]] == list(range(1, 10))  # 2 + 2 + 3 + 2 iterations, numbered on
    # each phase stepped the world of its level: no vehicle at none, traffic at light
    none = load_training_checkpoint(whole / "curriculum" / "1-none")
    light = load_training_checkpoint(whole / "curriculum" / "2-light")
    assert none is not None and light is not None
    masks = [np.asarray(s["collector"]["env"]["entities"]["mask"]) for s in (none, light)]
    assert not masks[0].any() and masks[1].any()
    # the light phase started from the none phase's final model (same spec, weights carried on)
    first = torch.load(final_model_path(whole / "curriculum" / "1-none"), weights_only=True)
    last = torch.load(final_model_path(whole), weights_only=True)
    assert first["spec"] == last["spec"]
    parts = tmp_path / "parts"
    for stop in (3, 3):  # stops inside the none phase, then inside the light phase
        train("C2-fixed", "iatrpo", 0, parts, overrides, progress=False, config_file=config, stop_after=stop)
    train("C2-fixed", "iatrpo", 0, parts, overrides, progress=False, config_file=config)
    assert final_model_path(parts).read_bytes() == final_model_path(whole).read_bytes()
    assert _metrics(parts) == rows


def test_a_matrpo_curriculum_trains_one_model_through_the_levels(tmp_path: Path) -> None:
    config = traffic_config_file("C2-fixed", "matrpo")
    overrides = {**TINY, "env_config": {"traffic": "light"}}
    run = train("C2-fixed", "matrpo", 0, tmp_path / "m", overrides, progress=False, config_file=config)
    assert is_done(run / "curriculum" / "1-none") and not (run / "curriculum" / "2-light").exists()
    assert [int(r[0]) for r in _metrics(run)[1:]] == [1, 2, 3, 4]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"curriculum_iterations": [2]}, r"curriculum_iterations' = \[2\] must give one iteration count per"),
        ({"traffic_curriculum": ["none", "rush"], "curriculum_iterations": [1, 1]},
         r"traffic_curriculum' level 'rush'.*unknown traffic level 'rush'"),
        ({"curriculum_iterations": [2, 0, 1]}, r"curriculum_iterations"),
    ],
)
def test_bad_curricula_are_named_errors(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        resolve_config("C2-fixed", "iatrpo", 0, {**TINY, **changes}, traffic_config_file("C2-fixed", "iatrpo"))
