"""Config errors name the field and the allowed values; nested tables merge key by key."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pytest

from simcore.config import ConfigError, bounded, choice, from_dict, nested, to_dict
from simcore.kinematics import KinematicsConfig
from simcore.rules import RewardConfig


@dataclass(frozen=True)
class Outer:
    steps: int = bounded(10, 1, None)
    mode: str = choice("a", ("a", "b"))
    pair: tuple[float, float] = bounded((0.0, 1.0), 0.0, None)
    limit: int | None = None
    reward: RewardConfig = nested(RewardConfig)  # noqa: RUF009 (a field with a default_factory)
    kinematics: KinematicsConfig = nested(KinematicsConfig)  # noqa: RUF009


def test_unknown_key_lists_allowed_keys() -> None:
    with pytest.raises(ConfigError, match=r"unknown config key\(s\) \['scael'\] for RewardConfig.*'scale'"):
        from_dict(RewardConfig, {"scael": 2.0})


def test_unknown_nested_key_names_the_nested_class() -> None:
    with pytest.raises(ConfigError, match=r"\['dtt'\] for KinematicsConfig"):
        from_dict(Outer, {"kinematics": {"dtt": 0.1}})


def test_out_of_range_names_field_and_range() -> None:
    with pytest.raises(ConfigError, match=r"'KinematicsConfig.dt' = 0.0 is out of range; allowed \(0.0, 1.0\]"):
        from_dict(KinematicsConfig, {"dt": 0.0})
    with pytest.raises(ConfigError, match=r"'RewardConfig.scale' = -1.0 is out of range"):
        from_dict(Outer, {"reward": {"scale": -1}})
    with pytest.raises(ConfigError, match=r"'Outer.steps' = 0 is out of range; allowed \[1, inf\)"):
        from_dict(Outer, {"steps": 0})
    with pytest.raises(ConfigError, match=r"'Outer.pair' = \(0.0, -1.0\) is out of range"):
        from_dict(Outer, {"pair": [0, -1]})
    with pytest.raises(ConfigError, match=r"'RewardConfig.goal_radius' = nan must be a finite number"):
        from_dict(RewardConfig, {"goal_radius": float("nan")})


def test_wrong_type() -> None:
    with pytest.raises(ConfigError, match=r"'Outer\.steps' = 1\.5 must be an integer"):
        from_dict(Outer, {"steps": 1.5})
    with pytest.raises(ConfigError, match=r"'Outer\.steps' = True must be an integer"):
        from_dict(Outer, {"steps": True})
    with pytest.raises(ConfigError, match=r"'RewardConfig\.scale' = 'big' must be a number"):
        from_dict(RewardConfig, {"scale": "big"})
    with pytest.raises(ConfigError, match=r"'Outer\.reward' must be a table"):
        from_dict(Outer, {"reward": 3.0})
    with pytest.raises(ConfigError, match=r"'Outer\.pair' = 3 must be a list"):
        from_dict(Outer, {"pair": 3})
    with pytest.raises(ConfigError, match=r"'Outer\.pair' .* must have 2 entries"):
        from_dict(Outer, {"pair": [1.0]})


def test_choice_lists_options() -> None:
    with pytest.raises(ConfigError, match=r"'RewardConfig.distance_sign' = 'positive' is not allowed; choose one of"):
        from_dict(RewardConfig, {"distance_sign": "positive"})
    with pytest.raises(ConfigError, match=r"'Outer.mode' = 'c' is not allowed; choose one of \['a', 'b'\]"):
        from_dict(Outer, {"mode": "c"})


def test_optional_fields_accept_none_and_values() -> None:
    assert from_dict(Outer, {"limit": 3}).limit == 3
    assert from_dict(Outer, {"limit": None}).limit is None


def test_nested_merge_keeps_other_defaults() -> None:
    cfg = from_dict(Outer, {"reward": {"scale": 2}, "kinematics": {"dt": 0.05}})
    assert cfg.reward.scale == 2.0 and isinstance(cfg.reward.scale, float)
    assert cfg.reward.goal_radius == RewardConfig().goal_radius
    assert cfg.reward.distance_divisor == 1000.0
    assert cfg.kinematics.dt == 0.05
    assert cfg.kinematics.v_max == KinematicsConfig().v_max
    assert cfg.steps == 10
    # merging onto a base keeps the base's earlier overrides
    again = from_dict(Outer, {"reward": {"goal_radius": 0.3}}, base=cfg)
    assert (again.reward.scale, again.reward.goal_radius, again.kinematics.dt) == (2.0, 0.3, 0.05)


def test_configs_are_frozen_and_round_trip() -> None:
    cfg = from_dict(Outer, {"mode": "b", "pair": [0.5, 2], "reward": {"distance_sign": "paper_literal"}})
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 3  # type: ignore[misc]
    assert from_dict(Outer, to_dict(cfg)) == cfg


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_float_fields_must_be_finite(value: float) -> None:
    """Unbounded ranges included: inf and nan are named errors, not accepted values."""
    with pytest.raises(ConfigError, match=r"'RewardConfig.distance_divisor' = .* must be a finite number"):
        from_dict(RewardConfig, {"distance_divisor": value})
    with pytest.raises(ConfigError, match="must be a finite number"):
        from_dict(KinematicsConfig, {"v_max": value})


def test_a_field_may_admit_infinity_explicitly() -> None:
    @dataclass(frozen=True)
    class Patience:
        seconds: float = bounded(10.0, 0.0, None, allow_inf=True, doc="wait at most this long (inf: forever)")

    assert from_dict(Patience, {"seconds": float("inf")}).seconds == float("inf")
    with pytest.raises(ConfigError, match="finite number"):
        from_dict(Patience, {"seconds": float("nan")})
