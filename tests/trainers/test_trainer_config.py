"""Training config: TOML + overrides deep-merged, unknown keys rejected, round trip through TOML."""

from __future__ import annotations

from pathlib import Path

import pytest

from simcore.config import ConfigError
from trainers.api import CONFIG_DIR, resolve_config
from trainers.config import build_config, config_to_toml, load_toml, parse_overrides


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
    env, _, algo = path.stem.rpartition("-")
    cfg = resolve_config(env, algo, 0)
    assert (cfg.env, cfg.algo) == (env, algo)
