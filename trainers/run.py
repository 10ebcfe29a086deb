"""A training run: its phases (from the run's algorithm), metrics, checkpoints, resume and final policy.

The run folder's layout and ``metrics.csv`` columns are :mod:`trainers.runfolder`'s; the
phases and each phase's model are the algorithm's (:mod:`trainers.algorithms`).

A phase (one TRPO training of one model) checkpoints every ``checkpoint_every``
iterations, at its end and when a call's iteration budget runs out. A checkpoint holds
the model, the critic's Adam state, the env's arrays and generator, the collector state,
the torch sampling generator and the trainer's numpy generator, so resuming reproduces
the uninterrupted run's metrics exactly (timing columns aside). Checkpoints hold only
tensors and plain Python values, so ``torch.load(weights_only=True)`` reads them.

Seeds: phase ``stage`` of seed ``s`` draws its env seed, torch init seed, sampling seed
and minibatch seed from ``numpy.random.SeedSequence([s, stage])``.

Partners (IATRPO with ``stage2_partners``, :mod:`trainers.partners`): they are loaded and
checked before anything is written (a named error for a partner of another env or an
unfinished one), recorded in ``partners.json`` when the run starts and compared with that
record when it resumes; the stage-2 collector gets a :class:`~trainers.partners.PartnerPool`
whose state (each partner env's partner, the draws' generator) is part of the checkpoint.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from simcore.batched_env import BatchedMultiAgentEnv
from simcore.domain import domain_of
from simcore.progress import Progress as SharedProgress
from simcore.registry import make_batched
from trainers.action_gains import ActionGains, gain_generator
from trainers.algorithms import Phase, get_algorithm
from trainers.checkpoints import (
    atomic_torch_save,
    load_model_file,
    load_training_checkpoint,
    model_payload,
    pretrained_model_path,
    save_training_checkpoint,
)
from trainers.config import TrainConfig
from trainers.curves import CurveWriter
from trainers.imitation import IMITATION_LOG, ImitationSettings, imitate
from trainers.model_spec import ModelSettings
from trainers.models import ActorCritic, stage2_from_stage1
from trainers.partner_records import check_recorded, write_records
from trainers.partners import PartnerPool, load_partners, partner_noise_generator, partner_rng
from trainers.rollout import Collector
from trainers.runfolder import (
    DONE_FILE,
    MODEL_FILE,
    TIMING_COLUMNS,
    MetricsLog,
    RunError,
    best_model_path,
    final_model_path,
    is_done,
    mark_done,
    metric_columns,
    metrics_path,
    model_meta,
    read_config,
    record_runtime_changes,
    write_config,
)
from trainers.update import CriticWorker, Iterations, UpdateSettings, critic_optimizer

__all__ = [  # the run-folder names are re-exported for code that imported them from here
    "DONE_FILE", "MODEL_FILE", "TIMING_COLUMNS", "RunError", "load_model_file", "run_training", "train_phase",
]


class TensorBoardMissingWarning(UserWarning):
    """The config asks for TensorBoard events (``runtime.tensorboard = true``) but ``tensorboard`` is not installed."""


def _tensorboard(run_dir: Path, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as error:  # a default dependency, but an environment may predate it
        warnings.warn(
            f"runtime.tensorboard = true but TensorBoard cannot be imported ({error}); {run_dir / 'tb'} is not "
            "written. Install it with `pip install tensorboard` (a default dependency of iamarl) or set "
            "runtime.tensorboard = false (`--set tensorboard=false`) to silence this",
            TensorBoardMissingWarning, stacklevel=2)
        return None
    return SummaryWriter(str(run_dir / "tb"))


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
    """The run's progress over all its iterations (:class:`simcore.progress.Progress`; a no-op without ``enabled``)."""

    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        self.bar = SharedProgress(total, initial=initial, unit="it", enabled=enabled)

    def update(self, stage: int, row: dict[str, Any]) -> None:
        self.bar.update(status=f"stage={stage}, success={row['success_rate']:.3f}, sps={row['samples_per_s']:.0f}")

    def close(self) -> None:
        self.bar.close()


def train_phase(
    cfg: TrainConfig,
    phase: Phase,
    previous: ActorCritic | None,
    metrics: MetricsLog | None,
    progress: Progress,
    budget: list[int | None],
    tb: Any = None,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
    carry: dict[str, Any] | None = None,
    critic_worker: CriticWorker | None = None,
    partners: list[ActorCritic] | None = None,
) -> ActorCritic | None:
    """Train (or resume) one phase; returns its final model, or None if the budget ran out.

    ``previous`` is the previous phase's final model, which a phase ``on_previous`` wraps.

    ``carry`` holds the previous phase's step and wall-time counters, so the metrics'
    ``env_steps``, ``agent_steps`` and ``wall_time`` accumulate over the whole run. With
    ``critic_worker`` the critic fits on its thread while the actor steps and the next
    rollout is collected (same results, see :mod:`trainers.update`). ``partners``: the frozen
    partner models of a phase with ``partners`` (:mod:`trainers.partners`)."""
    env_seed, init_seed, sample_seed, rng_seed = _seeds(cfg.seed, phase.stream)
    env_config = {**cfg.env_config, **dict(phase.env_config)}  # a curriculum phase's level on top
    env = make_batched(cfg.env, cfg.num_envs, solo=phase.solo, seed=env_seed, **env_config)
    agents = env.agent_names
    torch.manual_seed(init_seed)
    algorithm = get_algorithm(cfg.algo)
    model_settings = ModelSettings(hidden=cfg.hidden, init_log_std=cfg.init_log_std, obs_clip=cfg.obs_clip,
                                   normalize=cfg.normalize_obs, squash_mean=cfg.squash_mean,
                                   present_only=cfg.normalize_present_only, ma_module=cfg.ma_module,
                                   set_hidden=cfg.set_hidden, set_heads=cfg.set_heads, set_pool=cfg.set_pool,
                                   share_agents=cfg.share_agents, agent_frames=cfg.agent_frames,
                                   frame_centre=(float(cfg.frame_centre[0]), float(cfg.frame_centre[1])))
    if phase.continues:
        if previous is None:
            raise RunError(f"a curriculum phase of {cfg.algo} continues the previous phase's model, which is missing")
        spec = previous.spec
        if spec.obs_dim != env.layout.size:
            raise RunError(f"a curriculum phase at {dict(phase.env_config)} observes {env.layout.size} values, "
                           f"the model of the phase before {spec.obs_dim}; the levels must share one layout")
        model = previous
    elif phase.on_previous:
        if previous is None:
            raise RunError(f"phase {phase.stage} of {cfg.algo} builds on the previous phase's model, which is missing")
        spec = algorithm.model_spec(phase.stage, env.layout, env.num_agents, model_settings, previous.spec)
        model = stage2_from_stage1(previous, spec, cfg.stage2_min_log_std)
        if cfg.stage2_init:  # continue a finished run's stage 2 (e.g. an empty-road one, now in traffic)
            model = _continued(Path(cfg.stage2_init), spec)
    else:
        spec = algorithm.model_spec(phase.stage, env.layout, env.num_agents, model_settings)
        model = ActorCritic(spec)
    optimizer = critic_optimizer(model, cfg.vf_stepsize)
    pool = None
    if phase.partners:
        if not partners:
            raise RunError(f"phase {phase.stage} of {cfg.algo} trains with partners, but none were loaded")
        pool = PartnerPool(partners, cfg.num_envs, env.num_agents, cfg.stage2_partner_share,
                           partner_rng(cfg.seed, phase.stream), reward=cfg.stage2_partner_reward,
                           noise=cfg.stage2_partner_noise,
                           noise_generator=partner_noise_generator(cfg.seed, phase.stream))
    gains = None
    if phase.on_previous and cfg.stage2_action_gain_spread > 0.0:
        gains = ActionGains(cfg.num_envs, env.num_agents, cfg.stage2_action_gain_spread,
                            gain_generator(cfg.seed, phase.stream))
    collector = Collector(env, cfg.rollout_steps, torch.Generator().manual_seed(sample_seed), pool,
                          noise_correlation=cfg.exploration_correlation, gains=gains)
    rng = np.random.default_rng(rng_seed)
    settings = _settings(cfg, phase.max_kl)
    meta = model_meta(cfg, phase.stage, agents)
    counters: dict[str, Any] = {"env_steps": 0, "agent_steps": 0, "wall_time": 0.0}
    counters.update({k: v for k, v in (carry or {}).items() if k in counters})
    counters["best"] = -1.0
    start = 0
    state = load_training_checkpoint(phase.directory)
    if state is not None:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        collector.load_state_dict(state["collector"])
        rng.bit_generator.state = state["rng"]
        start, counters = int(state["iteration"]), dict(state["counters"])
    elif phase.on_previous and cfg.stage2_teacher:  # a fresh stage 2: first imitate the teacher (DAgger)
        phase.directory.mkdir(parents=True, exist_ok=True)
        imitate(model, lambda level, seed: _teacher_env(cfg, level, seed), cfg.teacher_levels,
                ImitationSettings(cfg.stage2_teacher, rounds=cfg.stage2_teacher_rounds,
                                  epochs=cfg.stage2_teacher_epochs, fit=cfg.stage2_teacher_fit,
                                  envs=cfg.stage2_teacher_envs,
                                  steps=cfg.stage2_teacher_steps,
                                  options={"hurry_x": cfg.stage2_teacher_hurry_x,
                                           "late_slope": cfg.stage2_teacher_late_slope}),
                cfg.seed, phase.directory / IMITATION_LOG, fit_threads=cfg.threads + int(cfg.critic_thread))
    if metrics is not None:
        metrics.truncate(phase.offset + start)

    def save_latest(iteration: int) -> None:
        save_training_checkpoint(
            {"iteration": iteration, "counters": counters, "model": model.state_dict(),
             "optimizer": optimizer.state_dict(), "collector": collector.state_dict(),
             "rng": rng.bit_generator.state, "spec": spec.to_dict(), **meta},
            phase.directory,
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
            atomic_torch_save(model_payload(model, {**meta, "iteration": row["iteration"]}),
                              best_model_path(phase.directory))
        if budget[0] is not None:
            budget[0] -= 1
        if saves:
            save_latest(it + 1)
        if out_of_budget and not done_now:
            return None
    if phase.iterations == 0:
        save_latest(0)
    atomic_torch_save(model_payload(model, {**meta, "iteration": phase.offset + phase.iterations}),
                      final_model_path(phase.directory))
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
    if is_done(run_dir):
        return True
    torch.set_num_threads(cfg.threads)
    algorithm = get_algorithm(cfg.algo)
    phases = algorithm.phases(cfg, run_dir)
    probe = make_batched(cfg.env, 1, seed=0, **cfg.env_config)
    partners, records = (load_partners(cfg, run_dir, probe.num_agents, probe.layout.size)
                         if any(p.partners for p in phases) else (None, []))
    run_dir.mkdir(parents=True, exist_ok=True)
    remove_dead_writers_temp_files(run_dir)
    resumed = (run_dir / "config.toml").is_file()
    stored = read_config(run_dir) if resumed else cfg
    if not resumed:
        write_config(run_dir, cfg)
    if records:
        (check_recorded if resumed else write_records)(run_dir, records)
    metrics = MetricsLog(metrics_path(run_dir), metric_columns(probe.agent_names))
    done_before = _completed_iterations(phases)
    record_runtime_changes(run_dir, stored, cfg, done_before)
    bar = Progress(sum(p.iterations for p in phases), done_before, progress)
    tb = _tensorboard(run_dir, cfg.tensorboard)
    curves = CurveWriter(run_dir, f"{cfg.env} {cfg.algo} seed {cfg.seed}", domain_of(cfg.env).agent_colours)

    def each_iteration(row: dict[str, Any]) -> None:
        curves.maybe_write()
        if on_iteration is not None:
            on_iteration(row)

    budget: list[int | None] = [stop_after]
    previous: ActorCritic | None = None
    pretrained = algorithm.pretrained(cfg)
    if pretrained is not None:
        previous, _ = load_model_file(pretrained_model_path(pretrained))
    worker = CriticWorker() if cfg.critic_thread else None
    try:
        carry: dict[str, Any] | None = None
        for phase in phases:
            final = final_model_path(phase.directory)
            if is_done(phase.directory) and final.is_file():
                previous, _ = load_model_file(final)
                carry = _counters(phase.directory)
                continue
            model = train_phase(cfg, phase, previous, metrics, bar, budget, tb, each_iteration, carry, worker,
                                partners)
            if model is None:
                return False
            if phase is phases[-1]:
                curves.write()  # before the run's DONE, which is written last
            mark_done(phase.directory)
            previous = model
            carry = _counters(phase.directory)
    finally:
        if worker is not None:
            worker.close()
        bar.close()
        if tb is not None:
            tb.close()
        if not is_done(run_dir):  # out of budget, stopped or failed: the picture shows every row written
            curves.write()
    return True


def _teacher_env(cfg: TrainConfig, level: str | None, seed: int) -> BatchedMultiAgentEnv:
    """A batched env of the run for stage2_teacher's DAgger at traffic ``level`` (None: the run's own)."""
    env_config = dict(cfg.env_config) if level is None else {**cfg.env_config, "traffic": level}
    return make_batched(cfg.env, cfg.stage2_teacher_envs, seed=seed, **env_config)


def _continued(run_dir: Path, spec: Any) -> ActorCritic:
    """The final model of the finished IATRPO run ``run_dir``, to continue its stage 2; a
    :class:`RunError` if it is missing or its model differs from the one this run trains."""
    path = final_model_path(run_dir)
    if not path.is_file():
        raise RunError(f"stage2_init: {str(path)!r} does not exist (give a finished IATRPO run folder)")
    model, _ = load_model_file(path)
    if model.spec != spec:
        mine, theirs = spec.to_dict(), model.spec.to_dict()
        differ = sorted(k for k in mine if mine[k] != theirs.get(k))
        raise RunError(f"stage2_init: the model in {str(path)!r} differs from this run's in {differ} "
                       "(same env, observation layout and network needed)")
    return model


def _completed_iterations(phases: list[Phase]) -> int:
    total = 0
    for phase in phases:
        if is_done(phase.directory):
            total += phase.iterations
            continue
        state = load_training_checkpoint(phase.directory)
        if state is not None:
            total += int(state["iteration"])
        break
    return total


def _counters(phase_dir: Path) -> dict[str, Any]:
    """The counters of a finished phase's last checkpoint (carried into the next phase)."""
    state = load_training_checkpoint(phase_dir)
    if state is None:
        raise RunError(f"finished phase {str(phase_dir)!r} has no checkpoint to carry its counters from")
    counters: dict[str, Any] = state["counters"]
    return counters


def remove_dead_writers_temp_files(run_dir: Path) -> None:
    """Delete the temporary files of atomic writes that a killed writer left behind (the
    caller holds the run folder's lock, so no live writer owns them)."""
    for tmp in sorted(run_dir.rglob(".*.tmp*")):
        if tmp.is_file():
            tmp.unlink()
            print(f"removed {tmp}, a temporary file a stopped writer left behind", file=sys.stderr)
