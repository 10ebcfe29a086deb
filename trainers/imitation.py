"""IATRPO stage 2's imitation warm start: DAgger of the MA module towards a scripted, privileged teacher.

With ``stage2_teacher`` set (``"gap-acceptance"``: :class:`lanechange.gap_acceptance.GapAcceptanceDriver`),
the first stage-2 phase of an IATRPO run does not start TRPO from the zero MA residual. It first
fits the MA module so that the policy's mean (frozen SA mean + MA residual) follows the teacher,
by DAgger (Ross, Gordon and Bagnell 2011):

* round 0: the teacher drives ``envs`` batched envs of each traffic level of the run (the
  curriculum's levels, then the run's own) for ``steps`` steps (autoreset); every active car's
  observation (the policy's own, noise included) is stored with the teacher's action as its
  label;
* rounds 1 to ``rounds``: the policy (its deterministic mean) drives, and the teacher, which
  keeps planning from wherever the policy took the car, labels every step;
* after each round the MA actor is fitted on all rows so far (``epochs`` epochs of Adam,
  learning rate ``lr``, minibatches of ``minibatch`` rows, squared error on the active cars'
  clipped labels); the actor's observation normaliser takes round 0's rows first. With
  ``fit = "all-rows"`` an epoch is one pass over all rows so far, so round ``r``'s fit costs
  ``r + 1`` times round 0's; with ``fit = "one-round"`` an epoch is as many rows as one round
  adds, drawn without replacement from all rows so far (a fresh permutation whenever one is
  used up), so every round's fit costs the same and ``R`` rounds fit ``R + 1`` rounds' worth
  of rows instead of ``(R + 1)(R + 2) / 2``.

The teacher reads the world's true states (every road user, no noise); the policy learns to do
what it does from its own observation (privileged-expert distillation, as in "learning by
cheating", Chen et al. 2019). Then TRPO continues from the imitated policy as usual (its critic
starts as stage 2's always does). The frozen SA module is untouched and execution stays
decentralised. Why: TRPO in traffic alone never learned to wait for a gap
(docs/traffic.md, "Why training in traffic stalls"), a behaviour the teacher shows in every
blocked lane change.

Every draw is seeded from the run's seed (:func:`imitation_seeds`), so a rerun (a resume before
the phase's first checkpoint) imitates exactly again. Each round's numbers (the driver's success
per level, the squared error) go to ``<phase dir>/imitation.json``, written atomically.
Memory: the rows are kept in preallocated float32 tensors,
``(rounds + 1) * levels * steps * envs`` rows of all agents' observations (about 470 MB at the
defaults on C2-fixed with 3 levels; 310 MB with 2). They are stored as the fit reads them: the
MA actor's normalised inputs and the frozen SA module's mean (:func:`_fit_inputs`), so a
minibatch runs the MA actor alone (1.6-1.8x faster a fit than running the whole policy,
bit for bit the same fit).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from simcore.atomic import atomic_write_bytes
from simcore.batched_env import ACTION_DIM, BatchedMultiAgentEnv
from trainers.config import TEACHER_FITS, TEACHERS
from trainers.models import ActorCritic
from trainers.threads import torch_threads

IMITATION_LOG = "imitation.json"
"""The file of each round's numbers, in the phase folder that imitated."""

INPUT_CHUNK = 16384
"""Rows per forward pass of :func:`_fit_inputs`."""

IMITATION_SEED_STREAM = 0x1417
"""Seed stream of the imitation's envs and minibatch order (beside the phases' own streams)."""


class Teacher(Protocol):
    """A scripted driver of a batched env's cars."""

    def restart(self, rows: np.ndarray) -> None: ...

    def act(self) -> np.ndarray: ...


def make_teacher(name: str, env: BatchedMultiAgentEnv, options: Mapping[str, float] | None = None) -> Teacher:
    """The teacher ``name`` (one of :data:`TEACHERS`) driving ``env``, with ``options`` (its keyword arguments,
    e.g. :class:`~lanechange.gap_acceptance.GapAcceptanceDriver`'s ``hurry_x`` and ``late_slope``)."""
    if name == "gap-acceptance":
        from lanechange.gap_acceptance import GapAcceptanceDriver

        return GapAcceptanceDriver(env, **(options or {}))
    raise ValueError(f"stage2_teacher must be one of {list(TEACHERS)}, got {name!r}")


@dataclass(frozen=True)
class ImitationSettings:
    """The DAgger schedule (module docstring)."""

    teacher: str
    rounds: int = 4
    epochs: int = 6
    envs: int = 256
    steps: int = 400
    lr: float = 1e-3
    minibatch: int = 4096
    fit: str = "all-rows"
    """What an epoch of the fit is: ``all-rows`` or ``one-round`` (module docstring)."""
    options: Mapping[str, float] = field(default_factory=dict)
    """The teacher's keyword arguments (:func:`make_teacher`); empty: its defaults."""

    def __post_init__(self) -> None:
        if self.fit not in TEACHER_FITS:
            raise ValueError(f"ImitationSettings.fit must be one of {list(TEACHER_FITS)}, got {self.fit!r}")


def imitation_seeds(seed: int, round_: int, level: int) -> tuple[int, int]:
    """The env seed and the minibatch generator's seed of one round at one level."""
    a, b = np.random.SeedSequence([seed, IMITATION_SEED_STREAM, round_, level]).generate_state(2)
    return int(a), int(b)


def _policy_actions(model: ActorCritic, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        mean, _ = model.mean_log_std(torch.from_numpy(obs.astype(np.float32)).transpose(0, 1))
    out: np.ndarray = mean.transpose(0, 1).clamp(-1.0, 1.0).numpy().astype(np.float64)
    return out


def imitate(
    model: ActorCritic,
    make_env: Callable[[str | None, int], BatchedMultiAgentEnv],
    levels: Sequence[str | None],
    settings: ImitationSettings,
    seed: int,
    log_path: Path | None = None,
    fit_threads: int | None = None,
) -> list[dict[str, Any]]:
    """Fit ``model``'s MA actor to the teacher by DAgger (module docstring), in place.

    ``make_env(level, env_seed)`` builds a batched env of ``settings.envs`` envs at a traffic
    level (autoreset on). ``fit_threads``: torch's intra-op threads during the fits (None: as
    set); a run with the critic thread gives them its second core, idle while it imitates.
    Returns one record per round (also written to ``log_path``)."""
    if model.base is None:
        raise ValueError("imitation trains the MA module of an IATRPO stage-2 model (one with a frozen SA base)")
    n, d = model.spec.num_agents, model.spec.obs_dim  # the envs' agents and observation size
    per_round = len(levels) * settings.steps * settings.envs
    total = (settings.rounds + 1) * per_round
    round_obs = torch.zeros(per_round, n, d)  # the round's raw observations, then fitted as inputs_rows
    with torch.no_grad():
        input_dim = model.actor_inputs(round_obs[:1].transpose(0, 1)).shape[-1]
    inputs_rows = torch.zeros(total, n, input_dim)
    base_rows = torch.zeros(total, n, ACTION_DIM)
    label_rows = torch.zeros(total, n, ACTION_DIM)
    active_rows = torch.zeros(total, n, dtype=torch.bool)
    filled = 0
    records: list[dict[str, Any]] = []
    started = time.perf_counter()
    for round_ in range(settings.rounds + 1):
        record: dict[str, Any] = {"round": round_, "driver": "teacher" if round_ == 0 else "policy", "success": {}}
        start = filled
        for k, level in enumerate(levels):
            env_seed, _ = imitation_seeds(seed, round_, k)
            env = make_env(level, env_seed)
            obs, _ = env.reset(seed=env_seed)
            teacher = make_teacher(settings.teacher, env, settings.options)
            ended: list[np.ndarray] = []
            for _ in range(settings.steps):
                label = teacher.act()
                rows = slice(filled, filled + settings.envs)
                round_obs[filled - start : filled - start + settings.envs] = torch.from_numpy(obs.astype(np.float32))
                framed = model.frame_actions(torch.from_numpy(label.astype(np.float32)).transpose(0, 1))
                label_rows[rows] = framed.transpose(0, 1)  # in each agent's frame, as the fit's means
                active_rows[rows] = torch.from_numpy(env.active)
                filled += settings.envs
                action = label if round_ == 0 else _policy_actions(model, obs)
                obs, _, _, _, info = env.step(action)
                done = info["done"]
                if done.any():
                    restarted = np.flatnonzero(done)
                    teacher.restart(restarted)
                    ended.append(info["success"][restarted])
            record["success"][str(level)] = float(np.concatenate(ended).mean()) if ended else None
        if round_ == 0:
            model.update_normalizers(round_obs.transpose(0, 1), None, active_rows[:filled].transpose(0, 1))
        _fit_inputs(model, round_obs, inputs_rows[start:filled], base_rows[start:filled])
        _, fit_seed = imitation_seeds(seed, round_, len(levels))
        epoch_rows = filled if settings.fit == "all-rows" else per_round
        with torch_threads(fit_threads or torch.get_num_threads()):
            record["squared_error"] = _fit(model, inputs_rows[:filled], base_rows[:filled], label_rows[:filled],
                                           active_rows[:filled], settings, epoch_rows,
                                           torch.Generator().manual_seed(fit_seed))
        record["rows"] = filled
        record["seconds"] = round(time.perf_counter() - started, 1)
        records.append(record)
        if log_path is not None:
            payload = {"settings": asdict(settings), "levels": list(levels), "rounds": records}
            atomic_write_bytes(log_path, (json.dumps(payload, indent=1) + "\n").encode())
    return records


def _fit_inputs(model: ActorCritic, obs: torch.Tensor, inputs: torch.Tensor, base_mean: torch.Tensor) -> None:
    """The fit's fixed parts of rows ``obs [B, N, D]``, into ``inputs`` (the MA actor's normalised
    inputs) and ``base_mean`` (the frozen SA module's mean), both ``[B, N, ...]``: neither changes
    during the imitation (the normaliser takes round 0's rows before the first fit, the SA module
    is frozen), so the fit's minibatches run the MA actor only."""
    assert model.base is not None
    with torch.no_grad():
        for begin in range(0, obs.shape[0], INPUT_CHUNK):  # chunks bound the SA forward's temporaries
            rows = slice(begin, begin + INPUT_CHUNK)
            agent_major = obs[rows].transpose(0, 1)
            inputs[rows] = model.actor_inputs(agent_major).transpose(0, 1)
            base_mean[rows] = model.base.framed_mean(agent_major).transpose(0, 1)


def _fit(model: ActorCritic, inputs: torch.Tensor, base_mean: torch.Tensor, labels: torch.Tensor,
         active: torch.Tensor, settings: ImitationSettings, epoch_rows: int, generator: torch.Generator) -> float:
    """``settings.epochs`` epochs of ``epoch_rows`` rows each of Adam on the squared error of the
    policy mean: the MA actor's output on the rows' normalised ``inputs`` plus their frozen SA
    ``base_mean`` (:func:`_fit_inputs`).

    The rows come in minibatches from a stream of random permutations of all ``inputs.shape[0]``
    rows (a minibatch does not straddle two permutations); with ``epoch_rows`` = all rows an epoch
    is exactly one permutation. Returns the last epoch's mean error."""
    optimizer = torch.optim.Adam(list(model.actor.parameters()), lr=settings.lr)
    rows = inputs.shape[0]
    order, used = torch.empty(0, dtype=torch.long), 0
    error = float("nan")
    for _ in range(settings.epochs):
        summed, weight, taken = 0.0, 0.0, 0
        while taken < epoch_rows:
            if used == order.shape[0]:
                order, used = torch.randperm(rows, generator=generator), 0
            size = min(settings.minibatch, epoch_rows - taken, rows - used)
            idx = order[used:used + size]
            used += size
            taken += size
            mean = model.head(inputs[idx].transpose(0, 1)) + base_mean[idx].transpose(0, 1)
            w = active[idx].transpose(0, 1).unsqueeze(-1).to(mean.dtype)
            count = w.sum()
            if count == 0:
                continue
            loss = (((mean - labels[idx].transpose(0, 1)) ** 2) * w).sum() / count
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            summed += loss.item() * float(count)
            weight += float(count)
        error = summed / max(weight, 1.0)
    return error
