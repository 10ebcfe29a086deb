"""Frozen partners for IATRPO's partner-robust stage 2: loading, checking, recording, acting.

With ``stage2_partners`` (finished run folders of the same env: population A) and
``stage2_partner_share`` (``s``), the first ``round(s * num_envs)`` envs of the stage-2
batch are *partner envs*: in partner env ``k`` the learner plays slot ``k mod N`` and a
partner plays every other slot; the other envs stay self-play. Each partner env draws its
partner uniformly from the population at the start of every episode (a numpy generator of
its own, seeded from ``SeedSequence([seed, 2, PARTNER_STREAM])`` and checkpointed), so the
draws do not touch the learner's sampling generator.

Partners act with their full frozen final policy (the SA + MA modules of an IATRPO run,
or any run's actor), **deterministically** (the Gaussian mean, clipped to the action box):
the mixed teams of the evaluation meet deterministic partners, and this keeps the
partners' behaviour a function of the observation alone. The learner samples every slot as
before (same draws from its generator), its sample goes to the env where it plays, and the
slots a partner plays are masked out of the rollout's ``active`` mask
(:meth:`PartnerPool.learner_mask`): no sample of a partner's slot reaches the learner's
update (advantages, actor step, critic fit, normalisers all mask with ``active``).

Batching: the partners' actions are one forward pass per *partner* over the partner envs
that drew it (rows grouped with one index per partner), never a loop over envs;
``benchmarks/partner_actions.py`` compares that with evaluating every partner on every
partner env and selecting with a mask.

The run folder records the partners (``partners.json``: each folder, its env, algorithm,
seed and the SHA-256 of its ``final/model.pt``); a resumed run re-reads them and refuses
when a partner is missing or its model changed (:func:`check_recorded`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from simcore.atomic import atomic_write_text
from simcore.config import ConfigError
from trainers.checkpoints import load_model_file
from trainers.config import TrainConfig
from trainers.models import ActorCritic
from trainers.runfolder import RunError, complete_run

PARTNERS_FILE = "partners.json"
PARTNER_STREAM = 0x9A27  # the third word of the partner draws' seed sequence (not the trainer's four seeds)
FIELD = "schedule.stage2_partners"


@dataclass(frozen=True)
class PartnerRecord:
    """One partner as the run folder records it."""

    path: str  # as given in the config
    env: str
    algo: str
    seed: int
    model_sha256: str


def model_sha256(path: Path) -> str:
    """SHA-256 of a model file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_partners(
    cfg: TrainConfig, run_dir: Path, num_agents: int, obs_dim: int
) -> tuple[list[ActorCritic], list[PartnerRecord]]:
    """The partners of ``cfg`` (frozen models) and their records; named errors for a partner that is
    this run itself, missing, unfinished, of another env or of another observation layout."""
    models, records = [], []
    for k, given in enumerate(cfg.stage2_partners):
        where = f"{FIELD}[{k}] = {given!r}"
        folder = Path(given)
        if folder.resolve() == Path(run_dir).resolve():
            raise ConfigError(f"{where} is this run's own folder; partners are other, finished runs")
        try:
            partner_cfg, final = complete_run(folder)
        except RunError as error:
            raise RunError(f"{where}: {error}") from None
        if partner_cfg.env != cfg.env:
            raise ConfigError(f"{where} is a run of env {partner_cfg.env!r}; this run trains {cfg.env!r} "
                              "(partners must be runs of the same env)")
        model, _ = load_model_file(final)
        if (model.spec.num_agents, model.spec.obs_dim) != (num_agents, obs_dim):
            raise ConfigError(f"{where} has {model.spec.num_agents} agents with {model.spec.obs_dim} observation "
                              f"values; this run has {num_agents} with {obs_dim} (another env config?)")
        model.freeze()
        models.append(model)
        records.append(PartnerRecord(given, partner_cfg.env, partner_cfg.algo, partner_cfg.seed,
                                     model_sha256(final)))
    return models, records


def write_records(run_dir: Path, records: Sequence[PartnerRecord]) -> Path:
    """Write ``partners.json`` (atomically)."""
    text = json.dumps({"partners": [asdict(r) for r in records]}, indent=2) + "\n"
    return atomic_write_text(Path(run_dir) / PARTNERS_FILE, text)


def check_recorded(run_dir: Path, records: Sequence[PartnerRecord]) -> None:
    """On resume: the partners loaded now must be the recorded ones (same folders, same model bytes);
    a :class:`RunError` naming the partner otherwise. Writes the file if it is missing."""
    path = Path(run_dir) / PARTNERS_FILE
    if not path.is_file():
        write_records(run_dir, records)
        return
    stored = [PartnerRecord(**r) for r in json.loads(path.read_text(encoding="utf-8"))["partners"]]
    if [r.path for r in stored] != [r.path for r in records]:
        raise RunError(f"{path} records the partners {[r.path for r in stored]}, the config now names "
                       f"{[r.path for r in records]}; a resumed run keeps its partners")
    for old, new in zip(stored, records, strict=True):
        if old != new:
            raise RunError(f"partner {new.path!r} changed since this run started (its final/model.pt has "
                           f"SHA-256 {new.model_sha256[:12]}..., {path} recorded {old.model_sha256[:12]}...; "
                           f"or its env/algo/seed differ): resuming would not be the same run")


class PartnerPool:
    """Which slots of which envs the partners play, and their actions (see the module docstring)."""

    def __init__(self, models: Sequence[ActorCritic], num_envs: int, num_agents: int, share: float,
                 rng: np.random.Generator) -> None:
        if not models:
            raise ValueError("PartnerPool needs at least one partner model")
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"stage2_partner_share must be in [0, 1], got {share}")
        self.models = list(models)
        self.num_envs, self.num_agents = num_envs, num_agents
        self.count = round(share * num_envs)  # partner envs: 0 .. count - 1
        self.rng = rng
        learner_slot = np.arange(self.count) % num_agents
        plays = np.zeros((num_envs, num_agents), dtype=bool)
        plays[: self.count] = True
        plays[np.arange(self.count), learner_slot] = False
        self.partner_slots = torch.from_numpy(plays)  # [E, N] a partner plays this slot
        self.current = np.zeros(self.count, dtype=np.int64)  # the partner of each partner env
        self.new_episodes(np.arange(self.count))

    def new_episodes(self, rows: np.ndarray) -> None:
        """Draw a partner for every partner env among ``rows`` (envs whose episode starts now)."""
        rows = np.asarray(rows)
        rows = rows[rows < self.count]
        if rows.size:
            self.current[rows] = self.rng.integers(len(self.models), size=rows.size)

    def learner_mask(self, active: Tensor) -> Tensor:
        """``active [E, N]`` without the slots the partners play (what the learner learns from)."""
        return active & ~self.partner_slots

    def overlay(self, obs: Tensor, learner_actions: Tensor) -> Tensor:
        """``learner_actions [E, N, 2]`` with the partners' deterministic actions in their slots."""
        if not self.count:
            return learner_actions
        partner = torch.zeros((self.count, self.num_agents, learner_actions.shape[-1]))
        with torch.no_grad():
            for p, model in enumerate(self.models):  # one batched pass per partner over the envs that drew it
                rows = torch.from_numpy(np.flatnonzero(self.current == p))
                if rows.numel():
                    mean, _ = model.mean_log_std(obs[rows].transpose(0, 1))
                    partner[rows] = mean.transpose(0, 1).clamp(-1.0, 1.0)
        out = learner_actions.clone()
        plays = self.partner_slots[: self.count]
        out[: self.count] = torch.where(plays[..., None], partner, learner_actions[: self.count])
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"current": torch.from_numpy(self.current.copy()), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.current[...] = np.asarray(state["current"])
        self.rng.bit_generator.state = state["rng"]


def partner_rng(seed: int, stage: int) -> np.random.Generator:
    """The partner draws' generator of phase ``stage`` of seed ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, stage, PARTNER_STREAM]))
