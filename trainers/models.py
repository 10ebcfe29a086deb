"""Actor-critic models of the three algorithms, all agents stacked in one module.

One class, :class:`ActorCritic`, covers every algorithm through its :class:`ModelSpec`:

==================  ====================  =========================================
model               actor input           critic input
==================  ====================  =========================================
independent         full observation      full observation
matrpo              full observation      own obs + others' obs + others' actions
iatrpo stage 1 (SA) own + goal            own + goal
iatrpo stage 2      own + others (MA)     own + others (MA)
  (+ frozen SA)     mean = SA + MA        value = SA + MA
==================  ====================  =========================================

A Gaussian policy with a state-independent log-std per agent. Its mean is ``tanh`` of the
network output (``squash_mean``), so the mean lies inside the action box ``[-1, 1]``; the
sample is not squashed (the env clips it). Without the tanh a trained SA mean saturates
far outside the box (|mean| of 1.3-4 seen on C2-fixed), where the clipping hides any
change of the mean from the env, and the stage-2 MA output (added to the SA mean, not
squashed) gets no learning signal until it has pulled the mean back into the box.

Stage 2 holds the stage-1 model as ``base`` (parameters frozen, normaliser frozen); its
MA output layers start at zero and its log-std starts at the SA log-std (raised to the
config's ``stage2_min_log_std`` where lower), so the stage-2 mean and value equal the
stage-1 ones exactly at the start. In the centralised (MATRPO) critic an inactive other's
action is zeroed (the others part of the observation already says who is present).

Which columns each model reads is each algorithm's choice (``model_spec`` of
:mod:`trainers.algorithms`); :func:`build_spec` looks the algorithm up by name.

With ``spec.ma_module`` a set module (:mod:`trainers.set_networks`), the actor and critic
that read others are :class:`~trainers.set_networks.SetNetwork` s with a
:class:`~trainers.set_networks.SetNorm`; MATRPO's centralised set critic reads each other
agent as one element (its own + goal columns, its masked action, its active flag). With
``spec.share_agents`` every parameter, normaliser statistic and the log-std has a leading
axis of 1, shared by every agent (one policy trained on all agents' samples:
:meth:`ActorCritic.pool_agents`), and :meth:`ActorCritic.for_agents` rebuilds such a model
for another number of agents and others with the same weights.

With ``spec.agent_frames`` (:mod:`trainers.frames`) each agent reads its observation in a
frame of its own (:meth:`ActorCritic.to_frame`: a mirror or a half turn, column signs and
offsets) and its action mean is mapped back (:meth:`ActorCritic.frame_actions`);
:meth:`ActorCritic.framed_mean` is the mean in the agents' frames, which the TRPO step and
DAgger's fit work in (with the actions and labels mapped into the frames too). Without
frames both maps return their input, so nothing changes by a bit.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from simcore.batched_env import ACTION_DIM
from simcore.observation import GOAL_DIM, OTHER_DIM, OWN_DIM, PRESENT, ObservationLayout
from trainers.algorithms import get_algorithm
from trainers.frames import frame_transform
from trainers.model_spec import AGENT_ELEMENT_DIM, ModelSettings, ModelSpec, ResizeError, set_layout
from trainers.networks import RunningNorm, StackedMLP
from trainers.set_networks import SetNetwork, SetNorm

__all__ = ["ActorCritic", "ModelSpec", "build_spec", "stage2_from_stage1"]


class _Identity(nn.Module):
    def update(self, x: Tensor, mask: Tensor | None = None) -> None:
        return None

    def forward(self, x: Tensor) -> Tensor:
        return x


class ActorCritic(nn.Module):
    """N agents' Gaussian actors and critics (see the module docstring)."""

    actor_cols: Tensor
    critic_cols: Tensor
    others_idx: Tensor
    frame_sign: Tensor  # (with agent frames only)
    frame_offset: Tensor
    action_sign: Tensor

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        self.spec = spec
        n = spec.num_agents
        self.register_buffer("actor_cols", torch.tensor(spec.actor_cols, dtype=torch.long), persistent=False)
        self.register_buffer("critic_cols", torch.tensor(spec.critic_cols, dtype=torch.long), persistent=False)
        others = [[j for j in range(n) if j != i] for i in range(n)]
        self.register_buffer("others_idx", torch.tensor(others, dtype=torch.long).reshape(n, n - 1), persistent=False)
        head_gain = 0.0 if spec.residual else 0.01
        value_gain = 0.0 if spec.residual else 1.0
        g = spec.parameter_agents
        self.actor_norm: RunningNorm | SetNorm | _Identity
        self.critic_norm: RunningNorm | SetNorm | _Identity
        self.actor: StackedMLP | SetNetwork
        self.critic: StackedMLP | SetNetwork
        actor_norm, actor = _network(spec, g, spec.actor_cols, 0, ACTION_DIM, head_gain)
        critic_norm, critic = _network(spec, g, spec.critic_cols, spec.central_extra, 1, value_gain)
        # registered in this order (normalisers, then networks): the state dict's order of the MLP models
        self.actor_norm, self.critic_norm, self.actor, self.critic = actor_norm, critic_norm, actor, critic
        self.log_std = nn.Parameter(torch.full((g, 1, ACTION_DIM), float(spec.init_log_std)))
        if spec.framed:  # per agent (shared weights or not): [N, 1, D] and [N, 1, 2]
            transforms = [frame_transform(name, spec.frame_centre, spec.obs_dim) for name in spec.agent_frames]
            self.register_buffer("frame_sign", torch.tensor([[t.obs_sign] for t in transforms]), persistent=False)
            self.register_buffer("frame_offset", torch.tensor([[t.obs_offset] for t in transforms]), persistent=False)
            self.register_buffer("action_sign", torch.tensor([[t.action_sign] for t in transforms]), persistent=False)
        self.base: ActorCritic | None = None
        if spec.base is not None:
            self.base = ActorCritic(spec.base)
            self.base.freeze()

    # ------------------------------------------------------------------ parameters
    def freeze(self) -> None:
        """Stop every parameter and normaliser of this module from changing."""
        for p in self.parameters():
            p.requires_grad_(False)
        for m in self.modules():
            if isinstance(m, RunningNorm):
                m.frozen = True

    def actor_parameters(self) -> list[nn.Parameter]:
        """Trainable actor parameters (the frozen base excluded), each ``[N, ...]``."""
        return [*self.actor.parameters(), self.log_std]

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.critic.parameters())

    # ------------------------------------------------------------------ frames
    def to_frame(self, obs: Tensor) -> Tensor:
        """Agent-major ``obs [N, B, D]`` in each agent's own frame (:mod:`trainers.frames`; ``obs``
        itself without frames)."""
        if not self.spec.framed:
            return obs
        return obs * self.frame_sign + self.frame_offset

    def frame_actions(self, actions: Tensor) -> Tensor:
        """Agent-major actions ``[N, B, 2]`` between the env's and each agent's frame (both ways:
        the map is its own inverse; ``actions`` itself without frames)."""
        if not self.spec.framed:
            return actions
        return actions * self.action_sign

    # ------------------------------------------------------------------ inputs
    def critic_features(self, obs: Tensor, actions: Tensor | None, active: Tensor | None) -> Tensor:
        """Critic input ``[N, B, C]`` from agent-major ``obs [N, B, D]``; the centralised critic
        appends every other agent's observation and (masked) action ``[N, B, 2]``."""
        obs = self.to_frame(obs)
        own = obs[..., self.critic_cols]
        if not self.spec.central_critic:
            return own
        if actions is None or active is None:
            raise ValueError("the centralised critic needs the agents' actions and active masks")
        n, b = obs.shape[0], obs.shape[1]
        idx = self.others_idx
        acts = self.frame_actions(actions) * active.unsqueeze(-1).to(actions.dtype)
        if self.spec.is_set:  # one element per other agent: own + goal, action, active flag
            element = torch.cat([obs[..., : AGENT_ELEMENT_DIM - ACTION_DIM - 1], acts,
                                 active.unsqueeze(-1).to(obs.dtype)], dim=-1)
            others = element[idx].permute(0, 2, 1, 3).reshape(n, b, (n - 1) * AGENT_ELEMENT_DIM)
            return torch.cat([own, others], dim=-1)
        other_obs = obs[idx].permute(0, 2, 1, 3).reshape(n, b, -1)
        other_act = acts[idx].permute(0, 2, 1, 3).reshape(n, b, -1)
        return torch.cat([own, other_obs, other_act], dim=-1)

    def pool_agents(self, x: Tensor) -> Tensor:
        """``x [N, B, ...]`` as ``[1, N * B, ...]`` when every agent shares this module's actor
        (its TRPO step is then one policy's step on all agents' samples), else ``x`` itself."""
        if self.spec.share_agents and x.shape[0] > 1:
            return x.reshape(1, -1, *x.shape[2:])
        return x

    def for_agents(self, num_agents: int, num_others: int) -> ActorCritic:
        """This model, same weights and statistics, for ``num_agents`` agents observing
        ``num_others`` others each (:meth:`ModelSpec.for_agents`; a
        :class:`~trainers.model_spec.ResizeError` unless it shares its weights and reads the
        others as a set)."""
        model = ActorCritic(self.spec.for_agents(num_agents, num_others))
        model.load_state_dict(self.state_dict())
        for mine, theirs in zip(self.modules(), model.modules(), strict=True):
            if isinstance(mine, RunningNorm) and isinstance(theirs, RunningNorm):
                theirs.frozen = mine.frozen
        model.train(self.training)
        return model

    def update_normalizers(self, obs: Tensor, actions: Tensor | None, active: Tensor) -> None:
        """Fold a batch (agent-major, rows where ``active``) into the running statistics
        (with ``spec.present_only``, an others slot's columns only where the slot is present)."""
        self.actor_norm.update(self.to_frame(obs)[..., self.actor_cols], active)
        self.critic_norm.update(self.critic_features(obs, actions, active), active)

    # ------------------------------------------------------------------ heads
    def actor_inputs(self, obs: Tensor) -> Tensor:
        """The normalised actor input of agent-major ``obs`` (in each agent's frame)."""
        out: Tensor = self.actor_norm(self.to_frame(obs)[..., self.actor_cols])
        return out

    @property
    def squashed(self) -> bool:
        """Whether this module's own actor output goes through tanh (not for the residual MA head)."""
        return self.spec.squash_mean and not self.spec.residual

    def head(self, x: Tensor) -> Tensor:
        """This module's own contribution to the mean from normalised inputs ``x`` (no SA base)."""
        out: Tensor = self.actor(x)
        return torch.tanh(out) if self.squashed else out

    def framed_mean(self, obs: Tensor) -> Tensor:
        """Action mean ``[N, B, 2]`` in each agent's frame (the frozen SA mean included)."""
        mean = self.head(self.actor_inputs(obs))
        if self.base is not None:
            with torch.no_grad():
                base_mean = self.base.framed_mean(obs)
            mean = mean + base_mean
        return mean

    def mean_log_std(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """Action mean ``[N, B, 2]`` (in the env's frame) and log-std ``[N, 1, 2]`` for agent-major
        ``obs [N, B, D]``."""
        return self.frame_actions(self.framed_mean(obs)), self.log_std

    def value(self, obs: Tensor, actions: Tensor | None = None, active: Tensor | None = None) -> Tensor:
        """State value ``[N, B]`` (plus the frozen SA value in stage 2)."""
        v = self.critic(self.critic_norm(self.critic_features(obs, actions, active))).squeeze(-1)
        if self.base is not None:
            with torch.no_grad():
                v = v + self.base.value(obs, actions, active)
        return v


def build_spec(
    algo: str,
    stage: int,
    layout: ObservationLayout,
    num_agents: int,
    *,
    hidden: tuple[int, ...],
    init_log_std: float,
    obs_clip: float,
    normalize: bool,
    base: ModelSpec | None = None,
    squash_mean: bool = True,
    present_only: bool = False,
) -> ModelSpec:
    """The model of ``algo`` (and its phase ``stage``) on ``layout`` observations (see :mod:`trainers.algorithms`)."""
    settings = ModelSettings(hidden=hidden, init_log_std=init_log_std, obs_clip=obs_clip, normalize=normalize,
                             squash_mean=squash_mean, present_only=present_only)
    return get_algorithm(algo).model_spec(stage, layout, num_agents, settings, base)


def _network(
    spec: ModelSpec, groups: int, cols: tuple[int, ...], extra: int, out_dim: int, gain: float
) -> tuple[RunningNorm | SetNorm | _Identity, StackedMLP | SetNetwork]:
    """The normaliser and the network of one head reading observation columns ``cols`` and
    ``extra`` more (the centralised critic's others): a set module where the spec asks for one
    and the input holds a set, else the MLP."""
    width = len(cols) + extra
    layout = set_layout(cols, extra // AGENT_ELEMENT_DIM) if spec.is_set else None
    norm: RunningNorm | SetNorm | _Identity
    if layout is not None and layout.sets:
        norm = SetNorm(groups, layout, spec.obs_clip) if spec.normalize else _Identity()
        net = SetNetwork(groups, layout, out_dim, spec.hidden, kind=spec.ma_module, set_hidden=spec.set_hidden,
                         heads=spec.set_heads, pool=spec.set_pool, out_gain=gain)
        return norm, net
    presence = _presence_columns(cols, extra) if spec.present_only else None
    norm = RunningNorm(groups, width, spec.obs_clip, presence=presence) if spec.normalize else _Identity()
    return norm, StackedMLP(groups, width, out_dim, spec.hidden, out_gain=gain)


def _presence_columns(cols: tuple[int, ...], extra: int = 0) -> list[int]:
    """For each input column (observation column ``cols[i]``, then ``extra`` more), the
    input column of the present flag of the others slot it belongs to (-1: not an others
    slot's column, the flag itself, or a slot whose flag the input does not hold)."""
    first = OWN_DIM + GOAL_DIM
    where = {c: i for i, c in enumerate(cols)}
    out = []
    for c in cols:
        offset = c - first
        flag = first + (offset // OTHER_DIM) * OTHER_DIM + PRESENT
        out.append(where.get(flag, -1) if offset >= 0 and flag != c else -1)
    return out + [-1] * extra


def stage2_from_stage1(stage1: ActorCritic, spec: ModelSpec, min_log_std: float | None = None) -> ActorCritic:
    """The stage-2 model around a copy of the trained stage-1 model (frozen), starting at its policy.

    Its log-std starts at the SA log-std, raised to ``min_log_std`` where it is lower (None:
    the SA log-std as it is). The mean, and so the deterministic policy, equals the SA one
    at the start either way."""
    if (spec.agent_frames, spec.frame_centre) != (stage1.spec.agent_frames, stage1.spec.frame_centre):
        raise ResizeError(f"the stage-2 agent frames {list(spec.agent_frames)} about {spec.frame_centre} differ from "
                          f"its stage 1's {list(stage1.spec.agent_frames)} about {stage1.spec.frame_centre}")
    if spec.share_agents and not stage1.spec.share_agents:
        raise ResizeError("share_agents = true needs a stage 1 trained with share_agents = true (one SA module "
                          f"for every agent); this stage 1 has per-agent weights for {stage1.spec.num_agents} agents")
    model = ActorCritic(spec)
    assert model.base is not None
    model.base.load_state_dict(stage1.state_dict())
    model.base.freeze()
    with torch.no_grad():
        model.log_std.copy_(stage1.log_std if min_log_std is None else stage1.log_std.clamp(min=min_log_std))
    return model
