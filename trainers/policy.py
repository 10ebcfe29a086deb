"""Final policies of a finished run, one object per agent: numpy in, numpy out, no autograd.

``load_run(run_dir)`` reads a complete run folder (see :mod:`trainers.runfolder`) and
returns a :class:`LoadedRun` whose ``policies`` hold one :class:`AgentPolicy` per agent,
in agent index order. Env, algorithm, seed and env config come from the folder's
``config.toml``; a final model whose metadata disagrees with it is an error. Each policy
is that agent's slice of the stacked final model, so agents of different runs (seeds) can
be mixed freely. ``act(obs)`` takes observations in the env's
full layout (``[B, D]``, as :mod:`simcore.observation` lays them out) and returns clipped
actions ``[B, 2]``; ``sa_only=True`` (an algorithm with a single-agent module: IATRPO)
uses the frozen stage-1 SA module alone (the algorithm's ``policy_view``).

``load_run(run_dir, num_agents=N, num_others=K)`` rebuilds the final model for N agents
observing K others each (:meth:`trainers.models.ActorCritic.for_agents`), e.g. to run a
policy trained on up to 4 cars on 5: it works for a model trained with ``share_agents``
and a set module (or one that reads no others) and is a
:class:`~trainers.model_spec.ResizeError` naming the run otherwise. The agents beyond the
run's own are named ``agent<i>``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from trainers.algorithms import get_algorithm
from trainers.checkpoints import load_model_file
from trainers.model_spec import OWN_GOAL_DIM, SLOT_DIM, ResizeError
from trainers.models import ActorCritic
from trainers.networks import slice_agents
from trainers.runfolder import check_model_meta, complete_run, config_path, metrics_path


class AgentPolicy:
    """One agent's final policy (see the module docstring)."""

    def __init__(self, model: ActorCritic, index: int, agent_name: str, algo: str, seed: int = 0) -> None:
        spec = model.spec
        single = ActorCritic(spec.single_agent(index))
        single.load_state_dict(slice_agents(model.state_dict(), index))
        single.eval()
        self.model = single
        self.agent_name = agent_name
        self.algo = algo
        self.algorithm = get_algorithm(algo)
        self.obs_dim = spec.obs_dim
        self._rng = np.random.default_rng(seed)

    def act(
        self,
        obs: np.ndarray,
        *,
        deterministic: bool = True,
        sa_only: bool = False,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Actions ``[B, 2]`` in ``[-1, 1]`` for observations ``[B, D]``.

        ``deterministic`` returns the Gaussian mean; otherwise a sample drawn from ``rng``
        (default: the policy's own generator). ``sa_only`` uses the frozen SA module alone.
        """
        arr = np.asarray(obs, dtype=np.float32)
        if arr.ndim != 2 or arr.shape[1] != self.obs_dim:
            raise ValueError(f"obs must have shape [B, {self.obs_dim}], got {arr.shape}")
        module = self.algorithm.policy_view(self.model, sa_only=sa_only)
        with torch.no_grad():
            mean, log_std = module.mean_log_std(torch.from_numpy(arr)[None])
            out = mean[0].numpy().astype(np.float64)
            if not deterministic:
                gen = self._rng if rng is None else rng
                out = out + np.exp(log_std[0].numpy()) * gen.standard_normal(out.shape)
        return np.clip(out, -1.0, 1.0)


@dataclass
class LoadedRun:
    """A finished run folder and its final per-agent policies."""

    run_dir: Path
    env_name: str
    env_config: dict[str, Any]
    algo: str
    seed: int
    policies: list[AgentPolicy]
    metrics_csv: Path
    label: str = ""
    """How reports name the run's training (:meth:`trainers.algorithms.Algorithm.label`, e.g.
    ``iatrpo+partners``); empty: ``algo``."""


def load_run(run_dir: str | Path, *, num_agents: int | None = None, num_others: int | None = None) -> LoadedRun:
    """The final policy of a complete run folder; :class:`~trainers.runfolder.RunError` if it is not complete
    or its final model does not belong to its ``config.toml``. With ``num_agents`` or ``num_others``
    (None: the run's own) the model is rebuilt for them (see the module docstring)."""
    root = Path(run_dir)
    config, final = complete_run(root)
    model, meta = load_model_file(final)
    check_model_meta(meta, config, final, config_path(root))
    agents = list(meta["agents"])
    spec = model.spec
    n = spec.num_agents if num_agents is None else num_agents
    k = (spec.obs_dim - OWN_GOAL_DIM) // SLOT_DIM if num_others is None else num_others
    if (n, k) != (spec.num_agents, (spec.obs_dim - OWN_GOAL_DIM) // SLOT_DIM):
        try:
            model = model.for_agents(n, k)
        except ResizeError as error:
            raise ResizeError(f"run {str(root)!r} cannot be loaded for {n} agents and {k} others: {error}") from None
        agents = agents[:n] + [f"agent{i}" for i in range(len(agents), n)]
    policies = [AgentPolicy(model, i, name, config.algo, seed=config.seed * 1000 + i) for i, name in enumerate(agents)]
    return LoadedRun(
        run_dir=root, env_name=config.env, env_config=dict(config.env_config), algo=config.algo, seed=config.seed,
        policies=policies, metrics_csv=metrics_path(root), label=get_algorithm(config.algo).label(config),
    )
