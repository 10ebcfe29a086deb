"""What an actor-critic model is made of, as plain data (torch-free): :class:`ModelSpec`, :class:`ModelSettings`.

A :class:`ModelSpec` is everything :class:`trainers.models.ActorCritic` needs to rebuild a
model: which observation columns the actor and the critic read, whether the critic is
centralised, the layer sizes and the normaliser settings, and (IATRPO stage 2) the spec of
the frozen base module. Model files and checkpoints store it as a dict
(:meth:`ModelSpec.to_dict`). Each algorithm of :mod:`trainers.algorithms` turns an
observation layout and the config's :class:`ModelSettings` into the spec of each of its
phases; this module imports no torch, so that the algorithms and the run-folder code do not
either.

The multi-agent module (``ma_module``) is the paper's fixed-size MLP (``"mlp"``, the
default) or a set module (``"deepsets"``, ``"attention"``; :mod:`trainers.set_networks`)
that reads the observed others as a set. :func:`set_layout` says where the context and
the sets sit in a model's input. With ``share_agents`` every agent runs the same weights;
a spec with shared weights whose inputs do not depend on the number of agents or others
(a set module, or a module that reads no others) is rebuilt for other numbers by
:meth:`ModelSpec.for_agents`.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from typing import Any

from trainers.frames import check_frames, is_identity

OWN_GOAL_DIM = 10  # own (6) + goal (4): simcore.observation's OWN_DIM + GOAL_DIM (kept torch- and numpy-free here)
SLOT_DIM = 7  # simcore.observation.OTHER_DIM: one others slot, its present flag last
AGENT_ELEMENT_DIM = OWN_GOAL_DIM + 2 + 1  # the set critic's element per other agent: own + goal, action, active
MA_MODULES = ("mlp", "deepsets", "attention")
SET_POOLS = ("max", "mean", "sum")


class ResizeError(ValueError):
    """A model cannot be rebuilt for another number of agents or others (and why)."""


@dataclass(frozen=True)
class SetLayout:
    """Where a set module's parts sit in its (flat) input: ``context`` leading columns, then
    each set as ``(start, count, dim)``: ``count`` elements of ``dim`` columns from input
    column ``start``, each element's last column its present flag."""

    context: int
    sets: tuple[tuple[int, int, int], ...]

    @property
    def size(self) -> int:
        return self.context + sum(count * dim for _, count, dim in self.sets)


def set_layout(cols: tuple[int, ...], extra_agents: int = 0) -> SetLayout:
    """The :class:`SetLayout` of an input of observation columns ``cols`` (own and goal columns
    first, then whole others slots) followed by ``extra_agents`` elements of the centralised
    set critic (:data:`AGENT_ELEMENT_DIM` each)."""
    context = sum(1 for c in cols if c < OWN_GOAL_DIM)
    slots = cols[context:]
    if tuple(cols[:context]) != tuple(c for c in cols if c < OWN_GOAL_DIM) or (
        slots and (slots[0] != OWN_GOAL_DIM or slots != tuple(range(OWN_GOAL_DIM, OWN_GOAL_DIM + len(slots)))
                   or len(slots) % SLOT_DIM)
    ):
        raise ValueError(f"a set module reads own/goal columns and then whole others slots; got columns {cols}")
    sets = []
    if slots:
        sets.append((context, len(slots) // SLOT_DIM, SLOT_DIM))
    if extra_agents:
        sets.append((context + len(slots), extra_agents, AGENT_ELEMENT_DIM))
    return SetLayout(context, tuple(sets))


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
    ma_module: str = "mlp"  # "mlp" (the paper's), "deepsets" or "attention" (trainers.set_networks)
    set_hidden: int = 64  # set module: width of the per-other encoder and of the pooled vector
    set_heads: int = 4  # attention: heads (set_hidden must be a multiple)
    set_pool: str = "max"  # deepsets: pooling over the present others ("max", "mean", "sum")
    share_agents: bool = False  # one set of weights (and normaliser, log-std) for every agent
    agent_frames: tuple[str, ...] = ()  # one frame per agent (trainers.frames), or () for none
    frame_centre: tuple[float, float] = (0.0, 0.0)  # the frames' line or centre of symmetry
    base: ModelSpec | None = None

    def __post_init__(self) -> None:
        # interned, so a spec read back from a file pickles to the same bytes as a new one
        # (pickle writes a string repeated as the same object once)
        object.__setattr__(self, "ma_module", sys.intern(self.ma_module))
        object.__setattr__(self, "set_pool", sys.intern(self.set_pool))
        if self.ma_module not in MA_MODULES:
            raise ValueError(f"ModelSpec.ma_module = {self.ma_module!r}; choose one of {list(MA_MODULES)}")
        if self.set_pool not in SET_POOLS:
            raise ValueError(f"ModelSpec.set_pool = {self.set_pool!r}; choose one of {list(SET_POOLS)}")
        if self.set_hidden < 1 or self.set_heads < 1:
            raise ValueError(f"ModelSpec.set_hidden = {self.set_hidden} and set_heads = {self.set_heads} must be >= 1")
        if self.ma_module == "attention" and self.set_hidden % self.set_heads:
            raise ValueError(f"ModelSpec.set_hidden = {self.set_hidden} must be a multiple of set_heads = "
                             f"{self.set_heads} (each head gets set_hidden / set_heads columns)")
        check_frames(self.agent_frames, self.num_agents, "ModelSpec.agent_frames")

    @property
    def framed(self) -> bool:
        """Whether some agent reads its observation in a frame of its own (:mod:`trainers.frames`)."""
        return not is_identity(self.agent_frames)

    @property
    def is_set(self) -> bool:
        """Whether the actor and critic are set modules (a set module that reads no others is an MLP)."""
        return self.ma_module != "mlp"

    @property
    def parameter_agents(self) -> int:
        """The leading axis of every parameter and buffer: 1 with shared weights, else ``num_agents``."""
        return 1 if self.share_agents else self.num_agents

    @property
    def reads_others(self) -> bool:
        return any(c >= OWN_GOAL_DIM for c in (*self.actor_cols, *self.critic_cols)) or self.central_extra > 0

    def for_agents(self, num_agents: int, num_others: int) -> ModelSpec:
        """The same model for ``num_agents`` agents observing ``num_others`` others each (the base
        too): the same parameters fit it. :class:`ResizeError` unless every module shares its
        weights across agents and reads no fixed-size others input (a set module, or none)."""
        if num_agents < 1 or num_others < 0:
            raise ResizeError(f"num_agents = {num_agents} must be >= 1 and num_others = {num_others} >= 0")
        if self.framed:
            raise ResizeError(f"a model with agent frames {list(self.agent_frames)} has exactly {self.num_agents} "
                              "agents (one frame each)")
        if not self.share_agents:
            raise ResizeError(f"a model with per-agent weights (share_agents = false) has exactly {self.num_agents} "
                              "agents; only a model trained with share_agents = true runs for another number")
        if self.reads_others and not self.is_set:
            raise ResizeError(f"the {self.ma_module!r} module reads a fixed number of others "
                              f"({(self.obs_dim - OWN_GOAL_DIM) // SLOT_DIM} slots, {self.num_agents} agents); only a "
                              "set module (ma_module = \"deepsets\" or \"attention\") runs for another number")
        reads_slots = any(c >= OWN_GOAL_DIM for c in (*self.actor_cols, *self.critic_cols))
        if reads_slots and num_others < 1:
            raise ResizeError(f"a set module that reads the others slots needs num_others >= 1, got {num_others}")
        if self.central_critic and num_agents < 2:
            raise ResizeError(f"a centralised critic needs num_agents >= 2 (other agents to read), got {num_agents}")
        obs_dim = OWN_GOAL_DIM + SLOT_DIM * num_others

        def remap(cols: tuple[int, ...]) -> tuple[int, ...]:
            own_goal = tuple(c for c in cols if c < OWN_GOAL_DIM)
            return own_goal + tuple(range(OWN_GOAL_DIM, obs_dim)) if len(own_goal) < len(cols) else own_goal

        base = None if self.base is None else self.base.for_agents(num_agents, num_others)
        extra = (num_agents - 1) * AGENT_ELEMENT_DIM if self.central_critic else 0
        return dataclasses.replace(self, num_agents=num_agents, obs_dim=obs_dim, actor_cols=remap(self.actor_cols),
                                   critic_cols=remap(self.critic_cols), central_extra=extra, base=base)

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain data; the frame fields only where set, so that the model files of
        a spec without frames keep the bytes they had before frames existed."""
        data = dataclasses.asdict(self)

        def drop_unset(d: dict[str, Any]) -> None:
            if not d["agent_frames"]:
                del d["agent_frames"], d["frame_centre"]
            if d["base"] is not None:
                drop_unset(d["base"])

        drop_unset(data)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelSpec:
        data = dict(data)
        base = data.pop("base", None)
        for key in ("actor_cols", "critic_cols", "hidden", "agent_frames", "frame_centre"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data, base=None if base is None else cls.from_dict(base))

    def single_agent(self, index: int = 0) -> ModelSpec:
        """The same model for agent ``index`` alone (its slice of a stacked model, with its frame; the base too)."""
        base = None if self.base is None else self.base.single_agent(index)
        frames = self.agent_frames[index:index + 1] if self.agent_frames else ()
        return dataclasses.replace(self, num_agents=1, agent_frames=frames, base=base)


@dataclass(frozen=True)
class ModelSettings:
    """The config's model fields that every algorithm's spec shares (see ``[model]`` in :mod:`trainers.config`)."""

    hidden: tuple[int, ...]
    init_log_std: float
    obs_clip: float
    normalize: bool
    squash_mean: bool = True
    present_only: bool = False
    ma_module: str = "mlp"
    set_hidden: int = 64
    set_heads: int = 4
    set_pool: str = "max"
    share_agents: bool = False
    agent_frames: tuple[str, ...] = ()
    frame_centre: tuple[float, float] = (0.0, 0.0)

    def spec_fields(self) -> dict[str, Any]:
        """These settings as :class:`ModelSpec` keyword arguments."""
        return {"hidden": self.hidden, "init_log_std": self.init_log_std, "obs_clip": self.obs_clip,
                "normalize": self.normalize, "squash_mean": self.squash_mean, "present_only": self.present_only,
                "ma_module": self.ma_module, "set_hidden": self.set_hidden, "set_heads": self.set_heads,
                "set_pool": self.set_pool, "share_agents": self.share_agents, "agent_frames": self.agent_frames,
                "frame_centre": self.frame_centre}
