"""The written ``config.toml`` (tomli-w) loads back to the same config, for every tuned config."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from simcore.config import ConfigError, tomllib
from trainers.api import CONFIG_DIR, config_file_parts, resolve_config
from trainers.config import SECTIONS, TrainConfig, build_config, config_to_toml
from trainers.runfolder import read_config, write_config


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.toml")), ids=lambda p: p.name)
def test_every_tuned_config_round_trips_through_config_toml(tmp_path: Path, path: Path) -> None:
    env, _, algo = config_file_parts(path)  # <env>[-<variant>]-<algo>.toml, e.g. C2-fixed-traffic-iatrpo.toml
    cfg = resolve_config(env, algo, 3, None, path)
    write_config(tmp_path, cfg)
    loaded = read_config(tmp_path)
    assert loaded == cfg
    for field in dataclasses.fields(TrainConfig):  # same values *and* types (1.0 stays a float, 64 an int)
        assert type(getattr(loaded, field.name)) is type(getattr(cfg, field.name)), field.name
    table = tomllib.loads((tmp_path / "config.toml").read_text())
    assert list(table) == ["algo", "seed", *[s for s in SECTIONS if s]]  # sectioned, in the documented order


def test_nested_env_config_strings_and_floats_round_trip() -> None:
    cfg = build_config({"env": "R2", "algo": "matrpo", "stage1_dir": 'runs/a "quoted" \\ path',
                        "max_kl": 1e-7, "env_config": {"max_steps": 50, "reward": {"scale": 2.5}}})
    text = config_to_toml(cfg)
    assert build_config(tomllib.loads(text)) == cfg
    assert tomllib.loads(text)["env"]["config"] == {"max_steps": 50, "reward": {"scale": 2.5}}
    assert math.isclose(tomllib.loads(text)["trpo"]["max_kl"], 1e-7, rel_tol=0, abs_tol=0)


def test_a_value_toml_cannot_hold_is_a_config_error() -> None:
    cfg = build_config({"env": "R2", "algo": "matrpo"})
    object.__setattr__(cfg, "env_config", {"max_steps": None})  # past the checks: only the writer is under test
    with pytest.raises(ConfigError, match="cannot write the config to TOML"):
        config_to_toml(cfg)
