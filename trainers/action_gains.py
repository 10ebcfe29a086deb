"""Per-episode action gains: every car of a training env drives with its own responsiveness.

``stage2_action_gain_spread`` s > 0 (IATRPO's stage 2) multiplies each agent's clipped
command by a gain drawn per episode, per agent and per control (acceleration, steering) from
``U(1 - s, 1 + s)``; the env clips the product to the action box again, so a gain above 1
makes small commands act harder and leaves a saturated one saturated, and a gain below 1
takes away authority (a car that brakes and turns more gently). For the learner the gains are
part of the env's dynamics: the stored action and its log-probability are the policy's own
sample, as without gains. The point (issue 14): in self-play a car meets a copy of itself that
answers its moves exactly as it would, so its manoeuvre gets tuned to that copy; with gains,
its copy (and it) drives a little differently in every episode.

The gains are drawn from a generator of their own (:func:`gain_generator`, checkpointed with
the collector), so the policy's sampling draws are the same as without gains; with s = 0
(the default) nothing is drawn and nothing changes. Evaluation never uses gains.

Hand-written (not a Gymnasium wrapper): the batched env is stepped by the collector, whose
per-env autoreset rows say where a new episode, and so a new draw, starts.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

GAIN_STREAM = 7  # the SeedSequence word that tells the gains' stream from the others of a run


def gain_generator(seed: int, stage: int) -> np.random.Generator:
    """The action gains' generator of phase ``stage`` of seed ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, stage, GAIN_STREAM]))


class ActionGains:
    """Gains ``[E, N, 2]`` for ``num_envs`` envs of ``num_agents`` agents, drawn per episode."""

    def __init__(self, num_envs: int, num_agents: int, spread: float, rng: np.random.Generator) -> None:
        if not 0.0 < spread < 1.0:
            raise ValueError(f"stage2_action_gain_spread must lie in (0, 1) for gains, got {spread!r}")
        self.spread = spread
        self.rng = rng
        self.gains = np.empty((num_envs, num_agents, 2))
        self.new_episodes(np.arange(num_envs))

    def new_episodes(self, rows: np.ndarray) -> None:
        """Draw fresh gains for the envs ``rows`` (whose episodes start)."""
        s = self.spread
        self.gains[rows] = self.rng.uniform(1.0 - s, 1.0 + s, size=(len(rows), *self.gains.shape[1:]))

    def apply(self, commands: np.ndarray) -> np.ndarray:
        """``commands [E, N, 2]`` times the gains (in place; the env clips the product)."""
        commands *= self.gains
        return commands

    def state_dict(self) -> dict[str, Any]:
        """The gains (a tensor) and the generator's state, loadable with ``torch.load(weights_only=True)``."""
        return {"gains": torch.from_numpy(self.gains.copy()), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        gains = np.asarray(state["gains"])
        if gains.shape != self.gains.shape:
            raise ValueError(f"checkpointed action gains have shape {gains.shape}, this run's {self.gains.shape}")
        self.gains[...] = gains
        self.rng.bit_generator.state = state["rng"]
