"""Frozen partners for IATRPO's partner-robust stage 2: loading, checking, recording, acting.

With ``stage2_partners`` (finished run folders of the same env: population A) and
``stage2_partner_share`` (``s``), the first ``round(s * num_envs)`` envs of the stage-2
batch are *partner envs*: in partner env ``k`` the learner plays slot ``k mod N`` and a
partner plays every other slot; the other envs stay self-play. Each partner env draws its
partner uniformly from the population at the start of every episode (a numpy generator of
its own, seeded from ``SeedSequence([seed, 2, PARTNER_STREAM])`` and checkpointed), so the
draws do not touch the learner's sampling generator.

Partners act with their full frozen final policy (the SA + MA modules of an IATRPO run,
or any run's actor), by default **deterministically** (the Gaussian mean, clipped to the
action box): the mixed teams of the evaluation meet deterministic partners, and this keeps
the partners' behaviour a function of the observation alone. ``stage2_partner_noise`` > 0
adds that multiple of each partner's own policy std of Gaussian noise (a torch generator of
its own, :func:`partner_noise_generator`, checkpointed), so the learner meets a wider spread
of each partner's behaviour. The learner samples every slot as
before (same draws from its generator), its sample goes to the env where it plays, and the
slots a partner plays are masked out of the rollout's ``active`` mask
(:meth:`PartnerPool.learner_mask`): no sample of a partner's slot reaches the learner's
update (advantages, actor step, critic fit, normalisers all mask with ``active``).

Reward (``stage2_partner_reward``, :meth:`PartnerPool.learner_rewards`): ``own`` keeps the
paper's per-agent reward. ``team`` gives the learner in a partner env its own reward plus the
partners' rewards of the same step; ``partner-gains`` its own plus only the positive part of
theirs (with the paper's reward: the goal reward when a partner arrives). Why: with its own
reward the learner on C2-fixed learned to reach its goal while the frozen partner, whose
convention it broke, left the road (the learner still active when that happened in
97-100 % of those episodes), which cost the learner nothing. ``team`` charges it for that,
but then giving way by leaving the road itself (-1 for it, +1 for the partner) pays as well
as driving on (+1, -1); ``partner-gains`` pays for both cars arriving and for nothing else.

Batching: partners of one model spec (a population of one algorithm's seeds) are stacked
into one frozen model along the agent axis (:func:`stack_partners`), and one forward pass
of it gives every partner's action on every partner env, from which each env's drawn
partner is selected; no loop over envs or partners. ``benchmarks/partner_actions.py``
measured this against one pass per partner over the envs that drew it (rows grouped by
partner): see ``docs/cross-play.md``.

The run folder records the partners (``partners.json``: each folder, its env, algorithm,
seed and the SHA-256 of its ``final/model.pt``; :mod:`trainers.partner_records`, torch-free);
a resumed run re-reads them and refuses when a partner is missing or its model changed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from simcore.config import ConfigError
from trainers.checkpoints import load_model_file
from trainers.config import PARTNER_REWARDS, TrainConfig
from trainers.model_spec import ModelSpec
from trainers.models import ActorCritic
from trainers.partner_records import PartnerRecord, model_sha256
from trainers.runfolder import RunError, complete_run

PARTNER_STREAM = 0x9A27  # the third word of the partner draws' seed sequence (not the trainer's four seeds)
FIELD = "schedule.stage2_partners"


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


class PartnerPool:
    """Which slots of which envs the partners play, and their actions (see the module docstring)."""

    def __init__(self, models: Sequence[ActorCritic], num_envs: int, num_agents: int, share: float,
                 rng: np.random.Generator, *, reward: str = "own", noise: float = 0.0,
                 noise_generator: torch.Generator | None = None) -> None:
        if not models:
            raise ValueError("PartnerPool needs at least one partner model")
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"stage2_partner_share must be in [0, 1], got {share}")
        if reward not in PARTNER_REWARDS:
            raise ValueError(f"stage2_partner_reward must be one of {list(PARTNER_REWARDS)}, got {reward!r}")
        self.models = list(models)
        self.num_envs, self.num_agents = num_envs, num_agents
        self.count = round(share * num_envs)  # partner envs: 0 .. count - 1
        self.rng = rng
        self.reward = reward
        if noise < 0.0 or (noise > 0.0 and noise_generator is None):
            raise ValueError(f"stage2_partner_noise must be >= 0 (and > 0 needs a noise_generator), got {noise}")
        self.noise, self.noise_generator = noise, noise_generator
        learner_slot = np.arange(self.count) % num_agents
        plays = np.zeros((num_envs, num_agents), dtype=bool)
        plays[: self.count] = True
        plays[np.arange(self.count), learner_slot] = False
        self.partner_slots = torch.from_numpy(plays)  # [E, N] a partner plays this slot
        self.current = np.zeros(self.count, dtype=np.int64)  # the partner of each partner env
        self._stacks = stack_partners(self.models)
        self._slot_in_stack: dict[int, np.ndarray] = {}  # first partner of a stack -> index in it per partner
        for ids, _ in self._stacks:
            where = np.full(len(self.models), -1, dtype=np.int64)
            where[ids] = np.arange(len(ids))
            self._slot_in_stack[ids[0]] = where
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

    def learner_rewards(self, rewards: np.ndarray) -> np.ndarray:
        """``rewards [E, N]`` as the learner learns from them (``stage2_partner_reward``): unchanged
        (``own``), or the learner's slot of each partner env given its own reward plus the partners'
        rewards of this step (``team``) or plus their positive parts only (``partner-gains``).
        Done agents' rewards are 0; the partners' slots are masked out of the update anyway."""
        if self.reward == "own" or not self.count:
            return rewards
        out = rewards.copy()
        c = self.count
        plays = self.partner_slots[:c].numpy()
        theirs = rewards[:c] if self.reward == "team" else np.maximum(rewards[:c], 0.0)
        bonus = np.where(plays, theirs, 0.0).sum(axis=1, keepdims=True)
        out[:c] = np.where(plays, rewards[:c], rewards[:c] + bonus)
        return out

    def overlay(self, obs: Tensor, learner_actions: Tensor) -> Tensor:
        """``learner_actions [E, N, 2]`` with the partners' actions in their slots (their means, plus
        ``noise`` times their std of Gaussian noise when that is > 0)."""
        if not self.count:
            return learner_actions
        c, n = self.count, self.num_agents
        x = obs[:c].transpose(0, 1)  # [N, C, D] agent-major observations of the partner envs
        partner = torch.zeros((c, n, learner_actions.shape[-1]))
        envs = torch.arange(c)
        with torch.no_grad():
            for ids, stacked in self._stacks:  # one forward pass per stack of partners, every partner env
                mean, log_std = stacked.mean_log_std(x.repeat(len(ids), 1, 1))  # [G * N, C, 2], partner-major
                if self.noise:  # every stacked partner draws, so the draws do not depend on who was drawn
                    noise = torch.randn(mean.shape, generator=self.noise_generator)
                    mean = mean + self.noise * torch.exp(log_std) * noise
                mean = mean.reshape(len(ids), n, c, -1).permute(2, 0, 1, 3)  # [C, G, N, 2]
                slot = torch.from_numpy(self._slot_in_stack[ids[0]][self.current])  # [C] (-1: not this stack)
                drawn = mean[envs, slot.clamp(min=0)].clamp(-1.0, 1.0)  # [C, N, 2]
                partner = torch.where((slot >= 0)[:, None, None], drawn, partner)
        out = learner_actions.clone()
        out[:c] = torch.where(self.partner_slots[:c, :, None], partner, learner_actions[:c])
        return out

    def state_dict(self) -> dict[str, Any]:
        state = {"current": torch.from_numpy(self.current.copy()), "rng": self.rng.bit_generator.state}
        if self.noise and self.noise_generator is not None:  # (the constructor ensures the generator)
            state["noise"] = self.noise_generator.get_state()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.current[...] = np.asarray(state["current"])
        self.rng.bit_generator.state = state["rng"]
        if self.noise and self.noise_generator is not None:
            if "noise" not in state:
                raise ValueError("this checkpoint has no partner noise state, but the run trains with "
                                 "stage2_partner_noise > 0")
            self.noise_generator.set_state(state["noise"])


def _with_agents(spec: ModelSpec, num_agents: int) -> ModelSpec:
    """``spec`` stacked to ``num_agents`` agents with per-agent weights (a shared-weights partner
    becomes one copy of its weights per agent: :func:`_per_agent_state`)."""
    base = None if spec.base is None else _with_agents(spec.base, num_agents)
    frames = spec.agent_frames * (num_agents // spec.num_agents)  # stacked copies keep their agents' frames
    return dataclasses.replace(spec, num_agents=num_agents, agent_frames=frames, share_agents=False, base=base)


def _per_agent_state(model: ActorCritic) -> dict[str, Tensor]:
    """``model``'s state with a leading axis of one entry per agent (shared weights repeated)."""
    state = model.state_dict()
    if not model.spec.share_agents:
        return state
    n = model.spec.num_agents
    return {key: value.expand(n, *value.shape[1:]) if value.dim() and value.shape[0] == 1 else value
            for key, value in state.items()}


def stack_partners(models: Sequence[ActorCritic]) -> list[tuple[list[int], ActorCritic]]:
    """The partner models as stacks of one spec each: ``(partner indices, one frozen model of
    G * N agents)``, partner ``ids[g]``'s agents at ``g * N .. g * N + N - 1`` (every parameter and
    buffer has a leading agent axis, so stacking is concatenating them). One forward pass of a
    stack acts for all its partners; a population of one algorithm's seeds is one stack."""
    groups: dict[ModelSpec, list[int]] = {}
    for k, model in enumerate(models):
        groups.setdefault(model.spec, []).append(k)
    stacks = []
    for spec, ids in groups.items():
        stacked = ActorCritic(_with_agents(spec, spec.num_agents * len(ids)))
        states = [_per_agent_state(models[k]) for k in ids]
        stacked.load_state_dict({key: torch.cat([st[key] for st in states]) for key in states[0]})
        stacked.freeze()
        stacked.eval()
        stacks.append((ids, stacked))
    return stacks


def partner_rng(seed: int, stage: int) -> np.random.Generator:
    """The partner draws' generator of phase ``stage`` of seed ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, stage, PARTNER_STREAM]))


def partner_noise_generator(seed: int, stage: int) -> torch.Generator:
    """The partners' action noise generator of phase ``stage`` of seed ``seed`` (its own stream)."""
    (word,) = np.random.SeedSequence([seed, stage, PARTNER_STREAM, 1]).generate_state(1, dtype=np.uint64)
    return torch.Generator().manual_seed(int(word))
