"""A training run: its phases, run folder, metrics, checkpoints, resume and final policy.

Run folder layout (``run_dir``)::

    config.toml            the resolved TrainConfig
    metrics.csv            one row per iteration of every phase (column ``stage``: 0 for
                           matrpo / independent, 1 and 2 for the IATRPO stages)
    tb/                    TensorBoard events (only if torch.utils.tensorboard imports)
    stage1/                IATRPO stage 1: checkpoints/, final/, DONE
    checkpoints/latest.pt  full training state of the last phase (atomic)
    checkpoints/best.pt    policy of the iteration with the best success rate so far
    final/model.pt         the final policy (see :mod:`trainers.policy`)
    DONE                   written last: the run is complete

Metrics columns: ``iteration`` (global, 1-based, continuing across IATRPO stages),
``stage``, cumulative ``env_steps`` / ``agent_steps`` (active agent-steps) and
``wall_time`` (seconds of rollouts + updates since the start of the run, accumulated
across stages and resumes), ``episodes`` ended this iteration and their ``success_rate``,
per agent ``return_<a>``, ``ep_len_<a>`` (steps the agent was active), ``reach_<a>``,
``kl_<a>``, ``value_loss_<a>``; then the means ``kl``, ``entropy``, ``value_loss``,
``step_fraction`` (accepted line-search fraction), ``samples_per_s`` and
``iteration_time``. Episode columns are ``nan`` where no episode ended in the iteration.

A phase (one TRPO training of one model) checkpoints every ``checkpoint_every``
iterations, at its end and when a call's iteration budget runs out. A checkpoint holds
the model, the critic's Adam state, the env's arrays and generator, the collector state,
the torch sampling generator and the trainer's numpy generator, so resuming reproduces
the uninterrupted run's metrics exactly (timing columns aside). Checkpoints hold only
tensors and plain Python values, so ``torch.load(weights_only=True)`` reads them.

Seeds: phase ``stage`` of seed ``s`` draws its env seed, torch init seed, sampling seed
and minibatch seed from ``numpy.random.SeedSequence([s, stage])``.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simcore.atomic import atomic_write_bytes
from simcore.registry import make_batched
from trainers.config import TrainConfig, config_to_toml
from trainers.models import ActorCritic, ModelSpec, build_spec, stage2_from_stage1
from trainers.rollout import Collector
from trainers.update import CriticWorker, Iterations, UpdateSettings, critic_optimizer

TIMING_COLUMNS = ("samples_per_s", "iteration_time", "wall_time")
MODEL_FILE = "model.pt"
DONE_FILE = "DONE"


class RunError(RuntimeError):
    """A run folder is missing, incomplete or inconsistent (the message says what)."""


# ---------------------------------------------------------------------- files
def atomic_torch_save(obj: Any, path: Path) -> None:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def model_payload(model: ActorCritic, meta: dict[str, Any]) -> dict[str, Any]:
    return {"spec": model.spec.to_dict(), "state": model.state_dict(), **meta}


def load_model_file(path: Path) -> tuple[ActorCritic, dict[str, Any]]:
    """The model stored by :func:`model_payload` and its metadata."""
    if not path.is_file():
        raise RunError(f"model file {str(path)!r} does not exist")
    payload = torch.load(path, map_location="cpu", weights_only=True)
    model = ActorCritic(ModelSpec.from_dict(payload["spec"]))
    model.load_state_dict(payload["state"])
    model.eval()
    meta = {k: v for k, v in payload.items() if k not in ("spec", "state")}
    return model, meta


# ---------------------------------------------------------------------- metrics
class MetricsLog:
    """``metrics.csv``: appended row by row; truncated to a checkpoint's iteration on resume."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.columns = columns
        if not path.exists():
            atomic_write_bytes(path, (",".join(columns) + "\n").encode())

    def truncate(self, last_iteration: int) -> None:
        with self.path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        kept = [r for r in rows if int(r["iteration"]) <= last_iteration]
        out = io.StringIO()
        writer = csv.DictWriter(out, self.columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(kept)
        atomic_write_bytes(self.path, out.getvalue().encode())

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.columns, lineterminator="\n").writerow({k: _fmt(row.get(k)) for k in self.columns})


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def metric_columns(agents: tuple[str, ...]) -> list[str]:
    cols = ["iteration", "stage", "env_steps", "agent_steps", "episodes", "success_rate"]
    for a in agents:
        cols += [f"return_{a}", f"ep_len_{a}", f"reach_{a}", f"kl_{a}", f"value_loss_{a}"]
    cols += ["kl", "entropy", "value_loss", "step_fraction", *TIMING_COLUMNS]
    return cols


def _tensorboard(run_dir: Path, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional
        return None
    return SummaryWriter(str(run_dir / "tb"))


# ---------------------------------------------------------------------- phases
@dataclass(frozen=True)
class Phase:
    """One TRPO training of one model."""

    stage: int  # 0: single-stage algorithm; 1, 2: IATRPO stages
    directory: Path
    iterations: int
    solo: bool
    max_kl: float
    offset: int  # global iteration number before this phase


def plan_phases(cfg: TrainConfig, run_dir: Path) -> list[Phase]:
    if cfg.algo != "iatrpo":
        return [Phase(0, run_dir, cfg.iterations, False, cfg.max_kl, 0)]
    kl1, kl2 = cfg.stage_max_kl
    phases = []
    offset = 0
    if not cfg.stage1_dir:
        phases.append(Phase(1, run_dir / "stage1", cfg.stage1_iterations, True, kl1, 0))
        offset = cfg.stage1_iterations
    phases.append(Phase(2, run_dir, cfg.stage2_iterations, False, kl2, offset))
    return phases


def stage1_model_path(stage1_dir: str | Path) -> Path:
    """The stage-1 final model inside a stage-1 folder or an IATRPO run folder."""
    root = Path(stage1_dir)
    for candidate in (root / "final" / MODEL_FILE, root / "stage1" / "final" / MODEL_FILE):
        if candidate.is_file():
            _, meta = load_model_file(candidate)
            if meta.get("stage") == 1:
                return candidate
    raise RunError(
        f"no finished IATRPO stage 1 under {str(root)!r} (looked for final/{MODEL_FILE} and "
        f"stage1/final/{MODEL_FILE} with stage 1)"
    )


def _seeds(seed: int, stage: int) -> tuple[int, int, int, int]:
    a, b, c, d = np.random.SeedSequence([seed, stage]).generate_state(4)
    return int(a), int(b), int(c), int(d)


def _settings(cfg: TrainConfig, max_kl: float) -> UpdateSettings:
    return UpdateSettings(
        max_kl=max_kl, cg_iters=cfg.cg_iters, cg_damping=cfg.cg_damping, fvp_subsample=cfg.fvp_subsample,
        backtracks=cfg.backtracks, gamma=cfg.gamma, lam=cfg.lam, entropy_coef=cfg.entropy_coef,
        normalize_advantages=cfg.normalize_advantages, vf_iters=cfg.vf_iters, vf_minibatches=cfg.vf_minibatches,
    )


def _nanmean(x: np.ndarray) -> float:
    return float(x.mean()) if x.size else float("nan")


class Progress:
    """tqdm over all iterations of the run (a no-op without ``enabled``)."""

    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="it", dynamic_ncols=True)

    def update(self, stage: int, row: dict[str, Any]) -> None:
        if self.bar is not None:
            self.bar.set_postfix(stage=stage, success=f"{row['success_rate']:.3f}",
                                 sps=f"{row['samples_per_s']:.0f}", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def train_phase(
    cfg: TrainConfig,
    phase: Phase,
    stage1: ActorCritic | None,
    metrics: MetricsLog | None,
    progress: Progress,
    budget: list[int | None],
    tb: Any = None,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
    carry: dict[str, Any] | None = None,
    critic_worker: CriticWorker | None = None,
) -> ActorCritic | None:
    """Train (or resume) one phase; returns its final model, or None if the budget ran out.

    ``carry`` holds the previous phase's step and wall-time counters, so the metrics'
    ``env_steps``, ``agent_steps`` and ``wall_time`` accumulate over the whole run. With
    ``critic_worker`` the critic fits on its thread while the actor steps and the next
    rollout is collected (same results, see :mod:`trainers.update`)."""
    env_seed, init_seed, sample_seed, rng_seed = _seeds(cfg.seed, phase.stage)
    env = make_batched(cfg.env, cfg.num_envs, solo=phase.solo, seed=env_seed, **cfg.env_config)
    agents = env.agent_names
    torch.manual_seed(init_seed)
    base_spec = stage1.spec if stage1 is not None else None
    spec = build_spec(
        cfg.algo, phase.stage, env.layout, env.num_agents, hidden=cfg.hidden, init_log_std=cfg.init_log_std,
        obs_clip=cfg.obs_clip, normalize=cfg.normalize_obs, base=base_spec, squash_mean=cfg.squash_mean,
    )
    if phase.stage == 2 and stage1 is not None:
        model = stage2_from_stage1(stage1, spec, cfg.stage2_min_log_std)
    else:
        model = ActorCritic(spec)
    optimizer = critic_optimizer(model, cfg.vf_stepsize)
    collector = Collector(env, cfg.rollout_steps, torch.Generator().manual_seed(sample_seed))
    rng = np.random.default_rng(rng_seed)
    settings = _settings(cfg, phase.max_kl)
    meta = {"env": cfg.env, "algo": cfg.algo, "seed": cfg.seed, "stage": phase.stage, "agents": list(agents),
            "env_config": dict(cfg.env_config)}
    ckpt_dir = phase.directory / "checkpoints"
    latest = ckpt_dir / "latest.pt"
    counters: dict[str, Any] = {"env_steps": 0, "agent_steps": 0, "wall_time": 0.0}
    counters.update({k: v for k, v in (carry or {}).items() if k in counters})
    counters["best"] = -1.0
    start = 0
    if latest.is_file():
        state = torch.load(latest, map_location="cpu", weights_only=True)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        collector.load_state_dict(state["collector"])
        rng.bit_generator.state = state["rng"]
        start, counters = int(state["iteration"]), dict(state["counters"])
    if metrics is not None:
        metrics.truncate(phase.offset + start)

    def save_latest(iteration: int) -> None:
        atomic_torch_save(
            {"iteration": iteration, "counters": counters, "model": model.state_dict(),
             "optimizer": optimizer.state_dict(), "collector": collector.state_dict(),
             "rng": rng.bit_generator.state, "spec": spec.to_dict(), **meta},
            latest,
        )

    iterations = Iterations(model, optimizer, collector, settings, rng, critic_worker)
    for it in range(start, phase.iterations):
        t0 = time.perf_counter()
        done_now = it + 1 == phase.iterations
        out_of_budget = budget[0] is not None and budget[0] <= 1
        saves = done_now or out_of_budget or (it + 1) % cfg.checkpoint_every == 0
        buf, stats = iterations.step(prefetch_next=not saves)  # no prefetch before a checkpoint
        dt = time.perf_counter() - t0
        samples = int(stats["samples"].sum())
        counters["env_steps"] += cfg.rollout_steps * cfg.num_envs
        counters["agent_steps"] += samples
        counters["wall_time"] += dt
        ep = buf.episodes
        row: dict[str, Any] = {
            "iteration": phase.offset + it + 1, "stage": phase.stage, "env_steps": counters["env_steps"],
            "agent_steps": counters["agent_steps"], "episodes": int(ep["success"].size),
            "success_rate": _nanmean(ep["success"].astype(float)),
            "kl": float(stats["kl"].mean()), "entropy": float(stats["entropy"].mean()),
            "value_loss": float(stats["value_loss"].mean()), "step_fraction": float(stats["step_fraction"].mean()),
            "samples_per_s": samples / dt, "iteration_time": dt, "wall_time": counters["wall_time"],
        }
        for i, a in enumerate(agents):
            row[f"return_{a}"] = _nanmean(ep["episode_return"][:, i])
            row[f"ep_len_{a}"] = _nanmean(ep["agent_length"][:, i].astype(float))
            row[f"reach_{a}"] = _nanmean(ep["reached"][:, i].astype(float))
            row[f"kl_{a}"] = float(stats["kl"][i])
            row[f"value_loss_{a}"] = float(stats["value_loss"][i])
        if metrics is not None:
            metrics.append(row)
        if tb is not None:
            for key, value in row.items():
                if key != "iteration" and isinstance(value, (int, float)) and not math.isnan(value):
                    tb.add_scalar(key, value, row["iteration"])
        if on_iteration is not None:
            on_iteration(row)
        progress.update(phase.stage, row)
        success = row["success_rate"]
        if not math.isnan(success) and success > counters["best"]:
            counters["best"] = success
            atomic_torch_save(model_payload(model, {**meta, "iteration": row["iteration"]}), ckpt_dir / "best.pt")
        if budget[0] is not None:
            budget[0] -= 1
        if saves:
            save_latest(it + 1)
        if out_of_budget and not done_now:
            return None
    if phase.iterations == 0:
        save_latest(0)
    atomic_torch_save(model_payload(model, {**meta, "iteration": phase.offset + phase.iterations}),
                      phase.directory / "final" / MODEL_FILE)
    return model


def run_training(
    cfg: TrainConfig,
    run_dir: Path,
    *,
    progress: bool = True,
    stop_after: int | None = None,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
) -> bool:
    """Train (or resume) the whole run into ``run_dir``; True when it is complete.

    ``stop_after`` caps the iterations done by this call (the run checkpoints and can be
    resumed); it is how tests and time-sliced jobs interrupt a run cleanly.
    """
    if (run_dir / DONE_FILE).is_file():
        return True
    torch.set_num_threads(cfg.threads)
    run_dir.mkdir(parents=True, exist_ok=True)
    config_path = run_dir / "config.toml"
    if not config_path.is_file():
        atomic_write_bytes(config_path, config_to_toml(cfg).encode())
    phases = plan_phases(cfg, run_dir)
    probe = make_batched(cfg.env, 1, seed=0, **cfg.env_config)
    metrics = MetricsLog(run_dir / "metrics.csv", metric_columns(probe.agent_names))
    done_before = _completed_iterations(phases)
    bar = Progress(sum(p.iterations for p in phases), done_before, progress)
    tb = _tensorboard(run_dir, cfg.tensorboard)
    budget: list[int | None] = [stop_after]
    stage1: ActorCritic | None = None
    if cfg.algo == "iatrpo" and cfg.stage1_dir:
        stage1, _ = load_model_file(stage1_model_path(cfg.stage1_dir))
    worker = CriticWorker() if cfg.critic_thread else None
    try:
        carry: dict[str, Any] | None = None
        for phase in phases:
            final = phase.directory / "final" / MODEL_FILE
            if (phase.directory / DONE_FILE).is_file() and final.is_file():
                stage1, _ = load_model_file(final)
                latest = phase.directory / "checkpoints" / "latest.pt"
                carry = torch.load(latest, map_location="cpu", weights_only=True)["counters"]
                continue
            model = train_phase(cfg, phase, stage1, metrics, bar, budget, tb, on_iteration, carry, worker)
            if model is None:
                return False
            atomic_write_bytes(phase.directory / DONE_FILE, b"done\n")
            stage1 = model
            carry = torch.load(phase.directory / "checkpoints" / "latest.pt", map_location="cpu",
                               weights_only=True)["counters"]
    finally:
        if worker is not None:
            worker.close()
        bar.close()
        if tb is not None:
            tb.close()
    return True


def _completed_iterations(phases: list[Phase]) -> int:
    total = 0
    for phase in phases:
        if (phase.directory / DONE_FILE).is_file():
            total += phase.iterations
            continue
        latest = phase.directory / "checkpoints" / "latest.pt"
        if latest.is_file():
            total += int(torch.load(latest, map_location="cpu", weights_only=True)["iteration"])
        break
    return total
