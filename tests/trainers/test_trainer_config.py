"""Training config: TOML (flat or sectioned) + overrides deep-merged, unknown keys rejected, round trip through TOML."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from simcore.config import ConfigError, tomllib
from trainers.api import CONFIG_DIR, config_file_parts, resolve_config
from trainers.config import (
    RUNTIME_FIELDS,
    SECTIONS,
    TrainConfig,
    build_config,
    config_to_toml,
    flatten,
    load_toml,
    parse_overrides,
    qualified_name,
)


def test_overrides_parse_and_merge_into_tables() -> None:
    over = parse_overrides(["max_kl=0.02", "hidden=[64, 64]", "env_config.max_steps=300",
                            "env_config.reward.scale=2", "tensorboard=false", "stage1_dir=runs/x"])
    cfg = build_config({"env_config": {"reward": {"goal_radius": 0.3}}}, over)
    assert cfg.max_kl == 0.02 and cfg.hidden == (64, 64) and cfg.tensorboard is False
    assert cfg.stage1_dir == "runs/x"
    assert cfg.env_config == {"max_steps": 300, "reward": {"goal_radius": 0.3, "scale": 2}}


def test_unknown_and_out_of_range_keys_are_rejected_by_name() -> None:
    with pytest.raises(ConfigError, match="unknown config key"):
        build_config({"max_klx": 1})
    with pytest.raises(ConfigError, match="gamma"):
        build_config({"gamma": 1.5})
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["max_kl"])


def test_resolved_config_round_trips_through_toml(tmp_path: Path) -> None:
    cfg = build_config({"env": "R3", "algo": "matrpo", "seed": 4, "env_config": {"reward": {"scale": 2.0}}})
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(cfg))
    assert build_config(load_toml(path)) == cfg


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_configs_are_valid(path: Path) -> None:
    env, _, algo = config_file_parts(path)  # <env>[-<variant>]-<algo>.toml, e.g. C2-fixed-traffic-iatrpo.toml
    cfg = resolve_config(env, algo, 0, None, path)
    assert (cfg.env, cfg.algo) == (env, algo)


def test_every_field_sits_in_exactly_one_section() -> None:
    placed = [name for keys in SECTIONS.values() for name in keys.values()]
    assert sorted(placed) == sorted(f.name for f in dataclasses.fields(TrainConfig))
    assert list(SECTIONS) == ["", "env", "schedule", "trpo", "model", "runtime"]
    assert RUNTIME_FIELDS == ("threads", "critic_thread", "checkpoint_every", "tensorboard")
    assert (qualified_name("max_kl"), qualified_name("env"), qualified_name("env_config"), qualified_name("seed")) == (
        "trpo.max_kl", "env.name", "env.config", "seed")


def test_flat_and_sectioned_sources_give_the_same_config() -> None:
    flat = {"env": "R2", "algo": "matrpo", "seed": 2, "max_kl": 0.02, "hidden": [64], "threads": 2,
            "num_envs": 8, "env_config": {"max_steps": 50}}
    sectioned = {"algo": "matrpo", "seed": 2, "env": {"name": "R2", "config": {"max_steps": 50}},
                 "schedule": {"num_envs": 8}, "trpo": {"max_kl": 0.02}, "model": {"hidden": [64]},
                 "runtime": {"threads": 2}}
    written = tomllib.loads(config_to_toml(build_config(flat)))
    assert build_config(flat) == build_config(sectioned) == build_config(written)
    sets = ["max_kl=0.03", "env.config.reward.scale=2", "env_config.max_steps=60"]
    mixed = build_config(sectioned, parse_overrides(sets))
    assert mixed.max_kl == 0.03 and mixed.env_config == {"max_steps": 60, "reward": {"scale": 2}}
    dotted = build_config(flat, parse_overrides(["trpo.max_kl=0.04", "env.name=R3", "runtime.tensorboard=false"]))
    assert (dotted.max_kl, dotted.env, dotted.tensorboard) == (0.04, "R3", False)


def test_sectioned_errors_name_the_section_and_the_field() -> None:
    with pytest.raises(ConfigError, match=r"unknown config key\(s\) \['trpo.max_klx'\].*\[trpo\] \["):
        build_config({"trpo": {"max_klx": 1}})
    with pytest.raises(ConfigError, match=r"unknown config key\(s\) \['schedule'\]"):
        build_config({"schedule": 3})  # a section name given a value, not a table
    with pytest.raises(ConfigError, match=r"'trpo.gamma' = 1.5 is out of range"):
        build_config({"trpo": {"gamma": 1.5}})
    with pytest.raises(ConfigError, match=r"'trpo.gamma' = 1.5 is out of range"):
        build_config({"gamma": 1.5})
    with pytest.raises(ConfigError, match=r"'env.name' = 'R9' is not allowed"):
        build_config({"env": {"name": "R9"}})
    with pytest.raises(ConfigError, match=r"'model.hidden' .* must be a list"):
        build_config({"model": {"hidden": 3}})
    with pytest.raises(ConfigError, match=r"'trpo.max_kl' is given twice"):
        build_config({"max_kl": 0.1, "trpo": {"max_kl": 0.2}})


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_configs_load_in_both_forms(path: Path, tmp_path: Path) -> None:
    """The shipped files are sectioned; the same settings written flat (as before) load to the same config."""
    sectioned = load_toml(path)
    assert set(sectioned) <= set(SECTIONS), "shipped configs are written in sections"
    flat = flatten(sectioned)
    env_config = flat.pop("env_config", {})
    text = "".join(f"{k} = {v!r}\n" for k, v in flat.items()).replace("True", "true").replace("False", "false")
    text += "[env_config]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in env_config.items())
    (tmp_path / "flat.toml").write_text(text)
    env = {"env": config_file_parts(path)[0]}  # the env the file is for (its frames, if any, are per agent)
    assert build_config(load_toml(tmp_path / "flat.toml"), env) == build_config(sectioned, env)
