"""The Python entry point of training: :func:`train` (used by ``iamarl train`` and ``iamarl reproduce``).

``train(env_name, algo, seed, run_dir, overrides)`` builds the config (the env x algo file
from ``trainers/configs/`` if there is one, then ``overrides``), and trains into ``run_dir``. A
finished run (``run_dir/DONE``) returns at once; a partial one resumes from its last
checkpoint with the config stored in the folder (overrides may change only the ``[runtime]``
fields :data:`~trainers.config.RUNTIME_FIELDS`). Safe to call from several processes on
different folders.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from simcore.config import ConfigError
from trainers.config import RUNTIME_FIELDS, TrainConfig, build_config, load_toml
from trainers.run import run_training
from trainers.runfolder import RunError, is_done, is_run_folder, read_config
from trainers.runlock import run_lock

CONFIG_DIR = Path(__file__).resolve().parent / "configs"


def default_config_file(env_name: str, algo: str) -> Path | None:
    """``trainers/configs/<env>-<algo>.toml`` if it exists (the tuned defaults)."""
    path = CONFIG_DIR / f"{env_name}-{algo}.toml"
    return path if path.is_file() else None


CONFIG_VARIANTS = ("traffic", "traffic-teacher", "partners", "partners-gen2", "symmetric", "symmetric-partners")
"""The training variants with tuned configs of their own, ``trainers/configs/<env>-<variant>-<algo>.toml``."""


def config_file_parts(path: str | Path) -> tuple[str, str | None, str]:
    """``(env, variant, algo)`` of a tuned config's file name ``<env>[-<variant>]-<algo>.toml``
    (``variant`` None for the env x algo defaults)."""
    rest, _, algo = Path(path).stem.rpartition("-")
    for variant in sorted(CONFIG_VARIANTS, key=len, reverse=True):
        if rest.endswith(f"-{variant}"):
            return rest.removesuffix(f"-{variant}"), variant, algo
    return rest, None, algo


def variant_config_file(env_name: str, algo: str, variant: str) -> Path:
    """``trainers/configs/<env>-<variant>-<algo>.toml``, a tuned config of a training variant
    (``traffic``, ``traffic-teacher``, ``partners``, ``symmetric``); a :class:`ConfigError` naming the tuned ones of
    that variant if the env x algo has none."""
    path = CONFIG_DIR / f"{env_name}-{variant}-{algo}.toml"
    if not path.is_file():
        have = sorted(p.name for p in CONFIG_DIR.glob(f"*-{variant}-*.toml") if config_file_parts(p)[1] == variant)
        raise ConfigError(f"no tuned {variant} config for {env_name} x {algo} ({str(path)!r}); tuned ones: {have}; "
                          "give --config FILE")
    return path


def traffic_config_file(env_name: str, algo: str) -> Path:
    """``trainers/configs/<env>-traffic-<algo>.toml``, the tuned config for training in traffic."""
    return variant_config_file(env_name, algo, "traffic")


def partners_config_file(env_name: str, algo: str) -> Path:
    """``trainers/configs/<env>-partners-<algo>.toml``, the tuned partner-robust stage 2 (its population)."""
    return variant_config_file(env_name, algo, "partners")


def resolve_config(
    env_name: str,
    algo: str,
    seed: int,
    overrides: Mapping[str, Any] | None = None,
    config_file: str | Path | None = None,
) -> TrainConfig:
    """Defaults <- config file (given, else ``trainers/configs/<env>-<algo>.toml``) <- overrides <- env/algo/seed."""
    file = Path(config_file) if config_file is not None else default_config_file(env_name, algo)
    data = load_toml(file) if file is not None else {}
    env_table = data.get("env")
    in_file = {"algo": data.get("algo"), "env": env_table.get("name") if isinstance(env_table, Mapping) else env_table}
    for name, given in (("env", env_name), ("algo", algo)):
        if in_file[name] is not None and in_file[name] != given:
            raise ConfigError(
                f"config file {str(file)!r} sets {name} = {in_file[name]!r} but the command asks for {given!r}; "
                f"make them agree or remove {name} from the file"
            )
    return build_config(data, overrides, {"env": env_name, "algo": algo, "seed": seed})


def changed_training_fields(a: TrainConfig, b: TrainConfig) -> list[str]:
    """Fields other than :data:`RUNTIME_FIELDS` whose values differ between ``a`` and ``b``."""
    return [f.name for f in dataclasses.fields(TrainConfig)
            if f.name not in RUNTIME_FIELDS and getattr(a, f.name) != getattr(b, f.name)]


def _stored_config(run_dir: Path, overrides: Mapping[str, Any] | None) -> TrainConfig:
    stored = read_config(run_dir)
    if not overrides:
        return stored
    merged = read_config(run_dir, overrides)
    changed = changed_training_fields(stored, merged)
    if changed:
        raise ConfigError(
            f"cannot change {changed} when resuming {str(run_dir)!r} (only {list(RUNTIME_FIELDS)} may change); "
            "start a new run folder instead"
        )
    return merged


def train(
    env_name: str,
    algo: str,
    seed: int,
    run_dir: str | Path,
    overrides: dict[str, Any] | None = None,
    *,
    progress: bool = True,
    config_file: str | Path | None = None,
    resume: bool = True,
    stop_after: int | None = None,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
) -> Path:
    """Train ``algo`` on ``env_name`` with ``seed`` into ``run_dir``; returns ``run_dir``.

    A complete run folder is returned untouched. An incomplete one is resumed if
    ``resume`` (else :class:`~trainers.runfolder.RunError`); its env, algo and seed must match.
    ``stop_after`` caps the iterations of this call (the run stays resumable).
    """
    root = Path(run_dir)
    if not is_run_folder(root):  # a new run: a bad config fails here, before any folder is made
        resolve_config(env_name, algo, seed, overrides, config_file)
    with run_lock(root):  # one writer per folder; a second one fails here, touching nothing
        return _train_locked(env_name, algo, seed, root, overrides, progress=progress, config_file=config_file,
                             resume=resume, stop_after=stop_after, on_iteration=on_iteration)


def _train_locked(
    env_name: str,
    algo: str,
    seed: int,
    root: Path,
    overrides: dict[str, Any] | None,
    *,
    progress: bool,
    config_file: str | Path | None,
    resume: bool,
    stop_after: int | None,
    on_iteration: Callable[[dict[str, Any]], None] | None,
) -> Path:
    if is_run_folder(root):
        if not resume and not is_done(root):
            raise RunError(f"run folder {str(root)!r} already holds a run; pass --resume to continue it")
        cfg = _stored_config(root, overrides)
        if (cfg.env, cfg.algo, cfg.seed) != (env_name, algo, seed):
            raise RunError(
                f"run folder {str(root)!r} holds env={cfg.env} algo={cfg.algo} seed={cfg.seed}, "
                f"not env={env_name} algo={algo} seed={seed}"
            )
    else:
        cfg = resolve_config(env_name, algo, seed, overrides, config_file)
    run_training(cfg, root, progress=progress, stop_after=stop_after, on_iteration=on_iteration)
    return root


def config_drift(
    env_name: str, algo: str, seed: int, run_dir: str | Path, overrides: Mapping[str, Any] | None
) -> list[str]:
    """Training fields whose value in ``run_dir/config.toml`` differs from what a new run would use now.

    Empty when the folder holds no run. A finished run is reused as it is, so this is how
    callers notice that the tuned configs (or their overrides) changed since it was trained.
    """
    if not is_run_folder(run_dir):
        return []
    return changed_training_fields(read_config(run_dir), resolve_config(env_name, algo, seed, overrides))
