"""What an actor-critic model is made of, as plain data (torch-free): :class:`ModelSpec`, :class:`ModelSettings`.

A :class:`ModelSpec` is everything :class:`trainers.models.ActorCritic` needs to rebuild a
model: which observation columns the actor and the critic read, whether the critic is
centralised, the layer sizes and the normaliser settings, and (IATRPO stage 2) the spec of
the frozen base module. Model files and checkpoints store it as a dict
(:meth:`ModelSpec.to_dict`). Each algorithm of :mod:`trainers.algorithms` turns an
observation layout and the config's :class:`ModelSettings` into the spec of each of its
phases; this module imports no torch, so that the algorithms and the run-folder code do not
either.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class ModelSpec:
    """Everything needed to rebuild an :class:`~trainers.models.ActorCritic` (stored in checkpoints)."""

    num_agents: int
    obs_dim: int
    actor_cols: tuple[int, ...]
    critic_cols: tuple[int, ...]
    central_critic: bool = False
    central_extra: int = 0  # centralised critic: width of the others' observations and actions
    hidden: tuple[int, ...] = (128, 128)
    init_log_std: float = 0.0
    obs_clip: float = 10.0
    normalize: bool = True
    residual: bool = False  # heads start at zero (the IATRPO MA module)
    squash_mean: bool = True  # tanh on the (non-residual) action mean, keeping it inside the action box
    present_only: bool = False  # others slots' statistics over the rows where the slot is present
    base: ModelSpec | None = None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelSpec:
        data = dict(data)
        base = data.pop("base", None)
        for key in ("actor_cols", "critic_cols", "hidden"):
            data[key] = tuple(data[key])
        return cls(**data, base=None if base is None else cls.from_dict(base))

    def single_agent(self) -> ModelSpec:
        """The same model for one agent (one agent's slice of a stacked model; the base too)."""
        base = None if self.base is None else self.base.single_agent()
        return dataclasses.replace(self, num_agents=1, base=base)


@dataclass(frozen=True)
class ModelSettings:
    """The config's model fields that every algorithm's spec shares (see ``[model]`` in :mod:`trainers.config`)."""

    hidden: tuple[int, ...]
    init_log_std: float
    obs_clip: float
    normalize: bool
    squash_mean: bool = True
    present_only: bool = False

    def spec_fields(self) -> dict[str, Any]:
        """These settings as :class:`ModelSpec` keyword arguments."""
        return {"hidden": self.hidden, "init_log_std": self.init_log_std, "obs_clip": self.obs_clip,
                "normalize": self.normalize, "squash_mean": self.squash_mean, "present_only": self.present_only}
