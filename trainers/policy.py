"""Final policies of a finished run, one object per agent: numpy in, numpy out, no autograd.

``load_run(run_dir)`` reads a complete run folder (see :mod:`trainers.run`) and returns a
:class:`LoadedRun` whose ``policies`` hold one :class:`AgentPolicy` per agent, in agent
index order. Each policy is that agent's slice of the stacked final model, so agents of
different runs (seeds) can be mixed freely. ``act(obs)`` takes observations in the env's
full layout (``[B, D]``, as :mod:`simcore.observation` lays them out) and returns clipped
actions ``[B, 2]``; ``sa_only=True`` (IATRPO only) uses the frozen stage-1 SA module alone.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from trainers.models import ActorCritic
from trainers.networks import slice_agents
from trainers.run import DONE_FILE, MODEL_FILE, RunError, load_model_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class AgentPolicy:
    """One agent's final policy (see the module docstring)."""

    def __init__(self, model: ActorCritic, index: int, agent_name: str, algo: str, seed: int = 0) -> None:
        spec = model.spec
        single = ActorCritic(_single_spec(spec))
        single.load_state_dict(slice_agents(model.state_dict(), index))
        single.eval()
        self.model = single
        self.agent_name = agent_name
        self.algo = algo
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
        module = self.model
        if sa_only:
            if self.algo != "iatrpo" or module.base is None:
                raise ValueError(f"sa_only=True needs an IATRPO stage-2 policy; this one is {self.algo!r}")
            module = module.base
        with torch.no_grad():
            mean, log_std = module.mean_log_std(torch.from_numpy(arr)[None])
            out = mean[0].numpy().astype(np.float64)
            if not deterministic:
                gen = self._rng if rng is None else rng
                out = out + np.exp(log_std[0].numpy()) * gen.standard_normal(out.shape)
        return np.clip(out, -1.0, 1.0)


def _single_spec(spec: Any) -> Any:
    from dataclasses import replace

    base = None if spec.base is None else _single_spec(spec.base)
    return replace(spec, num_agents=1, base=base)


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


def load_run(run_dir: str | Path) -> LoadedRun:
    """The final policy of a complete run folder; :class:`~trainers.run.RunError` if it is not complete."""
    root = Path(run_dir)
    if not root.is_dir():
        raise RunError(f"run folder {str(root)!r} does not exist")
    config_path = root / "config.toml"
    if not config_path.is_file():
        raise RunError(f"{str(root)!r} is not a run folder (no config.toml)")
    final = root / "final" / MODEL_FILE
    if not (root / DONE_FILE).is_file() or not final.is_file():
        raise RunError(f"run {str(root)!r} is incomplete (no {DONE_FILE} or final/{MODEL_FILE}); resume it with "
                       f"`iamarl train --run-dir {root} --resume`")
    with config_path.open("rb") as f:
        config = tomllib.load(f)
    model, meta = load_model_file(final)
    agents = list(meta["agents"])
    algo = str(meta["algo"])
    seed = int(meta["seed"])
    policies = [AgentPolicy(model, i, name, algo, seed=seed * 1000 + i) for i, name in enumerate(agents)]
    return LoadedRun(
        run_dir=root, env_name=str(meta["env"]), env_config=dict(config.get("env_config", {})), algo=algo,
        seed=seed, policies=policies, metrics_csv=root / "metrics.csv",
    )
