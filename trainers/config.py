"""The training config (one frozen dataclass) and how TOML files and ``--set`` overrides build it.

Every knob of a run is a field of :class:`TrainConfig`, validated by
:func:`simcore.config.from_dict` (unknown keys and out-of-range values are errors that
name the field). Sources are deep-merged in order - defaults, a TOML file, ``key=value``
overrides (dotted keys reach into tables, e.g. ``env_config.max_steps=300``) - and then
validated once; the run folder keeps the resolved config as ``config.toml``.

TRPO defaults are OpenAI baselines' MuJoCo ones (max_kl 0.01, cg_iters 10, cg_damping
0.1, gamma 0.99, lam 0.98, vf_iters 5, vf_stepsize 1e-3 with Adam); batch size
(``num_envs * rollout_steps`` env steps per iteration) and iteration counts are tuned
per env in ``trainers/configs/``.
"""

from __future__ import annotations

import ast
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simcore.config import ConfigError, bounded, choice, from_dict, to_dict
from simcore.registry import ENVIRONMENTS
from trainers.models import ALGORITHMS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class TrainConfig:
    """One training run: env, algorithm, schedule, TRPO and model hyper-parameters."""

    env: str = choice("C2-fixed", tuple(ENVIRONMENTS), doc="environment name")
    algo: str = choice("iatrpo", ALGORITHMS, doc="iatrpo (curriculum), matrpo or independent")
    seed: int = bounded(0, 0, None, doc="seed of the env generator and torch")
    env_config: dict[str, Any] = field(default_factory=dict, metadata={"doc": "overrides of the env's config"})
    # schedule
    num_envs: int = bounded(64, 1, None, doc="parallel envs in the batched env")
    rollout_steps: int = bounded(128, 1, None, doc="env steps per env per iteration")
    iterations: int = bounded(100, 0, None, doc="matrpo / independent: TRPO iterations")
    stage1_iterations: int = bounded(60, 0, None, doc="iatrpo: stage-1 (solo, SA) iterations")
    stage2_iterations: int = bounded(60, 0, None, doc="iatrpo: stage-2 (MA) iterations")
    stage1_dir: str = field(default="", metadata={"doc": "iatrpo: load stage 1 from this folder (skip it)"})
    # TRPO
    max_kl: float = bounded(0.01, 0.0, None, lo_open=True, doc="trust region: mean KL per update")
    stage2_max_kl: float = bounded(0.0, 0.0, None, doc="iatrpo stage 2 max_kl (0: same as max_kl)")
    stage2_min_log_std: float = bounded(
        -5.0, -5.0, 2.0,
        doc="iatrpo: stage 2 starts its log-std at max(SA log-std, this), per action dimension, so "
            "the MA module explores even when stage 1 has shrunk the noise (the default -5, the lowest "
            "init_log_std, leaves every SA log-std >= -5 as it is)",
    )
    cg_iters: int = bounded(10, 1, None, doc="conjugate-gradient iterations")
    cg_damping: float = bounded(0.1, 0.0, None, doc="Fisher damping")
    fvp_subsample: int = bounded(5, 1, None, doc="Fisher-vector products on every k-th sample")
    backtracks: int = bounded(10, 1, None, doc="line-search halvings")
    gamma: float = bounded(0.99, 0.0, 1.0, doc="discount")
    lam: float = bounded(0.98, 0.0, 1.0, doc="GAE lambda")
    entropy_coef: float = bounded(0.0, 0.0, None, doc="entropy bonus in the surrogate")
    normalize_advantages: bool = field(default=True, metadata={"doc": "standardise advantages per agent"})
    vf_iters: int = bounded(5, 0, None, doc="critic epochs per iteration")
    vf_stepsize: float = bounded(1e-3, 0.0, None, lo_open=True, doc="critic Adam learning rate")
    vf_minibatches: int = bounded(8, 1, None, doc="critic minibatches per epoch")
    # model
    hidden: tuple[int, ...] = bounded((128, 128), 1, None, doc="hidden layer sizes of actor and critic")
    init_log_std: float = bounded(0.0, -5.0, 2.0, doc="initial log-std of the Gaussian policy")
    normalize_obs: bool = field(default=True, metadata={"doc": "running observation normalisation"})
    squash_mean: bool = field(default=True, metadata={"doc": "tanh on the action mean (keeps it in the box)"})
    obs_clip: float = bounded(10.0, 0.0, None, lo_open=True, doc="clip of normalised inputs")
    # runtime
    threads: int = bounded(1, 1, 64, doc="torch intra-op threads")
    critic_thread: bool = field(
        default=True,
        metadata={"doc": "fit the critic on a second thread during the actor step and the next rollout "
                         "(same results, about 1.6x faster with a second core free)"},
    )
    checkpoint_every: int = bounded(5, 1, None, doc="iterations between checkpoints")
    tensorboard: bool = field(default=True, metadata={"doc": "write TensorBoard events if available"})

    def __post_init__(self) -> None:
        if not isinstance(self.env_config, Mapping):
            raise ConfigError(f"config field 'TrainConfig.env_config' must be a table, got {self.env_config!r}")
        if not isinstance(self.stage1_dir, str):
            raise ConfigError(f"config field 'TrainConfig.stage1_dir' must be a string, got {self.stage1_dir!r}")

    @property
    def stage_max_kl(self) -> tuple[float, float]:
        return self.max_kl, (self.stage2_max_kl or self.max_kl)


def deep_merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` merged in, recursing into tables."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML-ish literals (numbers, true/false, lists, quoted strings), else a string."""
    lowered = text.strip()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return tomllib.loads(f"v = {lowered}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return ast.literal_eval(lowered)
    except (ValueError, SyntaxError):
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["a=1", "env_config.max_steps=300"]`` -> nested dict."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ConfigError(f"override key {key!r} is not a dotted name")
        node: dict[str, Any] = {}
        leaf = node
        for part in parts[:-1]:
            leaf[part] = {}
            leaf = leaf[part]
        leaf[parts[-1]] = parse_value(value)
        out = deep_merge(out, node)
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    with p.open("rb") as f:
        return tomllib.load(f)


def build_config(*sources: Mapping[str, Any] | None) -> TrainConfig:
    """Deep-merge ``sources`` (later wins) and validate them into a :class:`TrainConfig`."""
    merged: dict[str, Any] = {}
    for src in sources:
        if src:
            merged = deep_merge(merged, src)
    return from_dict(TrainConfig, merged)


def config_to_toml(config: TrainConfig) -> str:
    """The resolved config as TOML text (scalars first, then the ``env_config`` table)."""
    data = to_dict(config)
    env_config = data.pop("env_config", {})
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items()]
    lines += _toml_table("env_config", env_config)
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ConfigError(f"cannot write {value!r} to TOML")


def _toml_table(name: str, table: Mapping[str, Any]) -> list[str]:
    lines = ["", f"[{name}]"]
    nested = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            nested.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in nested:
        lines += _toml_table(f"{name}.{key}", value)
    return lines


def config_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(TrainConfig)]
