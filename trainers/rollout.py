"""Rollout collection on a batched env: every agent of every env in one forward pass.

:class:`Collector` steps a :class:`~simcore.batched_env.BatchedMultiAgentEnv` for
``steps`` steps and fills a preallocated :class:`RolloutBuffer` (time-major ``[T, E, N, ...]``).
Episodes run across iterations (the env is never reset between them); the update
bootstraps where a rollout cuts an episode. Actions are sampled from the Gaussian; the
unclipped sample is stored (its log-probability is what TRPO's ratio needs) and the
clipped one is sent to the env. Per-agent episode lengths count the steps an agent was
active, so a car that reached its goal at step 80 of a 120-step episode has length 80.

The collector alternates between two buffers, so a rollout stays intact while the next
one is collected (the trainer collects iteration ``k + 1`` while the critic of iteration
``k`` is still fitting, see :mod:`trainers.update`).

The collector's own state (current observation, per-agent step counters) and the env's
arrays and generator are what a checkpoint stores (:meth:`Collector.state_dict`), so a
resumed run draws exactly the same future.

With ``partners`` (a :class:`trainers.partners.PartnerPool`, IATRPO's partner-robust stage
2) frozen partners act in their slots of the partner envs, a partner is drawn for every
partner env whose episode starts, and the buffer's ``active`` mask leaves out the slots the
partners play, so only the learner's own samples reach the update. Without it (the
default) nothing of this runs and the rollout is what it always was.

With ``noise_correlation`` rho > 0 the exploration noise of each env's agents is an AR(1)
process over the episode, ``n_t = rho n_(t-1) + sqrt(1 - rho^2) e_t`` (``e_t`` the fresh
standard normal draw of the step, the same draws as with rho = 0), restarted from ``e_t``
when the env's episode starts. Every step's noise stays N(0, 1), so the stored sample's
per-step Gaussian log-probability is still its marginal (the approximation gSDE makes for
PPO), while a brake or a swerve that was sampled lasts about ``1 / (1 - rho)`` steps: a
command that only matters when held (braking from top speed) gets explored. rho = 0 draws
exactly what it always did.

With ``gains`` (a :class:`trainers.action_gains.ActionGains`, ``stage2_action_gain_spread``)
every command sent to the env is scaled by its agent's gains of the episode, redrawn where an
episode starts; the buffer keeps the policy's own sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import Tensor

from simcore.batched_env import ACTION_DIM, BatchedMultiAgentEnv
from trainers.action_gains import ActionGains
from trainers.models import ActorCritic
from trainers.partners import PartnerPool


@dataclass
class RolloutBuffer:
    """Preallocated time-major buffers of one iteration."""

    obs: Tensor  # [T + 1, E, N, D] (the last row is the observation after the last step)
    actions: Tensor  # [T, E, N, 2] unclipped samples
    rewards: Tensor  # [T, E, N]
    terminated: Tensor  # [T, E, N] bool
    truncated: Tensor  # [T, E, N] bool
    active: Tensor  # [T + 1, E, N] bool (the last row: active after the last step)
    done: Tensor  # [T, E] bool
    final_obs: Tensor  # [T, E, N, D] valid where done
    episodes: dict[str, np.ndarray] = field(default_factory=dict)  # summaries of episodes ended this iteration

    @classmethod
    def empty(cls, steps: int, envs: int, agents: int, obs_dim: int) -> RolloutBuffer:
        t, e, n, d = steps, envs, agents, obs_dim
        return cls(
            obs=torch.zeros(t + 1, e, n, d),
            actions=torch.zeros(t, e, n, ACTION_DIM),
            rewards=torch.zeros(t, e, n),
            terminated=torch.zeros(t, e, n, dtype=torch.bool),
            truncated=torch.zeros(t, e, n, dtype=torch.bool),
            active=torch.zeros(t + 1, e, n, dtype=torch.bool),
            done=torch.zeros(t, e, dtype=torch.bool),
            final_obs=torch.zeros(t, e, n, d),
        )


def env_state_dict(env: BatchedMultiAgentEnv) -> dict[str, Any]:
    """:meth:`BatchedMultiAgentEnv.get_state` with every numpy array as a tensor and every numpy
    scalar as a Python number (for ``torch.save`` / ``torch.load(weights_only=True)``), nested
    parts included: the entity batch and an entity provider's own state (background traffic)."""
    converted: dict[str, Any] = _to_torch(env.get_state())
    return converted


def load_env_state(env: BatchedMultiAgentEnv, state: dict[str, Any]) -> None:
    """Inverse of :func:`env_state_dict`."""
    env.set_state(_to_numpy(state))


def _to_torch(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _to_torch(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_torch(v) for v in value)
    return value


def _to_numpy(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.numpy()
    if isinstance(value, dict):
        return {k: _to_numpy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_numpy(v) for v in value)
    return value


class Collector:
    """Steps ``env`` with ``model``'s stochastic policy (see the module docstring)."""

    def __init__(self, env: BatchedMultiAgentEnv, steps: int, generator: torch.Generator,
                 partners: PartnerPool | None = None, noise_correlation: float = 0.0,
                 gains: ActionGains | None = None) -> None:
        if not 0.0 <= noise_correlation < 1.0:
            raise ValueError(f"noise_correlation must lie in [0, 1), got {noise_correlation!r}")
        self.env = env
        self.noise_correlation = noise_correlation
        self.partners = partners
        self.gains = gains
        self.steps = steps
        self.generator = generator
        e, n = env.num_envs, env.num_agents
        d = env.layout.size
        self.buffers = (RolloutBuffer.empty(steps, e, n, d), RolloutBuffer.empty(steps, e, n, d))
        self._next_buffer = 0
        obs, info = env.reset()
        self.obs = torch.from_numpy(obs.astype(np.float32))
        self.active = torch.from_numpy(info["active"].copy())
        self.agent_steps = np.zeros((e, n), dtype=np.int64)
        self.noise = torch.zeros(n, e, ACTION_DIM)  # [N, E, 2] the AR(1) noise of the last step (rho > 0)
        self.noise_restarts = torch.ones(e, dtype=torch.bool)  # envs whose episode starts: fresh noise

    def _exploration_noise(self, shape: torch.Size) -> Tensor:
        """This step's standard normal noise ``[N, E, 2]``: fresh draws, or the AR(1) process (module docstring)."""
        fresh = torch.randn(shape, generator=self.generator)
        rho = self.noise_correlation
        if rho == 0.0:
            return fresh
        carried = self.noise.mul_(rho).add_(fresh, alpha=float(np.sqrt(1.0 - rho * rho)))
        self.noise = torch.where(self.noise_restarts.view(1, -1, 1), fresh, carried)
        self.noise_restarts.zero_()
        return self.noise

    def collect(self, model: ActorCritic) -> RolloutBuffer:
        """The next ``steps`` steps; the returned buffer is overwritten by the collect after next."""
        buf = self.buffers[self._next_buffer]
        self._next_buffer ^= 1
        env = self.env
        ended: dict[str, list[np.ndarray]] = {
            k: [] for k in ("success", "episode_length", "episode_return", "agent_length", "reached", "broken_agent",
                            "broken_course")
        }
        with torch.no_grad():
            for t in range(self.steps):
                buf.obs[t] = self.obs
                buf.active[t] = self._learning(self.active)
                mean, log_std = model.mean_log_std(self.obs.transpose(0, 1))
                noise = self._exploration_noise(mean.shape)
                action = (mean + torch.exp(log_std) * noise).transpose(0, 1)
                if self.partners is not None:
                    action = self.partners.overlay(self.obs, action)
                buf.actions[t] = action
                commands = action.clamp(-1.0, 1.0).numpy()
                if self.gains is not None:
                    commands = self.gains.apply(commands.astype(np.float64))
                obs, rewards, terminated, truncated, info = env.step(commands)
                active = info["active"]
                self.agent_steps += active
                learned = rewards if self.partners is None else self.partners.learner_rewards(rewards)
                buf.rewards[t] = torch.from_numpy(learned)
                buf.terminated[t] = torch.from_numpy(terminated)
                buf.truncated[t] = torch.from_numpy(truncated)
                done = info["done"]
                buf.done[t] = torch.from_numpy(done)
                if done.any():
                    rows = np.flatnonzero(done)
                    buf.final_obs[t, rows] = torch.from_numpy(info["final_obs"][rows].astype(np.float32))
                    for key in ("success", "episode_length", "episode_return", "reached", "broken_agent",
                                "broken_course"):
                        ended[key].append(info[key][rows].copy())
                    ended["agent_length"].append(self.agent_steps[rows].copy())
                    self.agent_steps[rows] = 0
                    self.noise_restarts[torch.from_numpy(rows)] = True
                    if self.partners is not None:  # autoreset started new episodes there: new partners
                        self.partners.new_episodes(rows)
                    if self.gains is not None:
                        self.gains.new_episodes(rows)
                self.obs = torch.from_numpy(obs.astype(np.float32))
                self.active = torch.from_numpy(env.active.copy())
        buf.obs[self.steps] = self.obs
        buf.active[self.steps] = self._learning(self.active)
        n = env.num_agents
        buf.episodes = {
            k: (np.concatenate(v) if v else np.zeros((0,) if k in ("success", "episode_length") else (0, n)))
            for k, v in ended.items()
        }
        return buf

    def _learning(self, active: Tensor) -> Tensor:
        """The rows the learner learns from: ``active`` without the partners' slots."""
        return active if self.partners is None else self.partners.learner_mask(active)

    def state_dict(self) -> dict[str, Any]:
        state = {
            "env": env_state_dict(self.env),
            "obs": self.obs.clone(),
            "active": self.active.clone(),
            "agent_steps": torch.from_numpy(self.agent_steps.copy()),
            "generator": self.generator.get_state(),
        }
        if self.partners is not None:
            state["partners"] = self.partners.state_dict()
        if self.noise_correlation > 0.0:
            state["noise"] = self.noise.clone()
            state["noise_restarts"] = self.noise_restarts.clone()
        if self.gains is not None:
            state["gains"] = self.gains.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_env_state(self.env, state["env"])
        self.obs = state["obs"].clone()
        self.active = state["active"].clone()
        self.agent_steps[...] = np.asarray(state["agent_steps"])
        self.generator.set_state(state["generator"])
        if self.partners is not None:
            if "partners" not in state:
                raise ValueError("this checkpoint has no partner state, but the run trains with stage2_partners")
            self.partners.load_state_dict(state["partners"])
        if self.noise_correlation > 0.0:
            if "noise" not in state:
                raise ValueError("this checkpoint has no exploration-noise state, but the run trains with "
                                 f"exploration_correlation = {self.noise_correlation}")
            self.noise = state["noise"].clone()
            self.noise_restarts = state["noise_restarts"].clone()
        if self.gains is not None:
            if "gains" not in state:
                raise ValueError("this checkpoint has no action-gain state, but the run trains with "
                                 f"stage2_action_gain_spread = {self.gains.spread}")
            self.gains.load_state_dict(state["gains"])
