"""Trained lane-change policies in SUMO traffic: per-level success, safety and traffic impact.

:func:`evaluate_policies` runs ``episodes`` episodes per traffic level with the policies'
deterministic actions (the env still adds the paper's action and observation noise) and
returns one :class:`LevelResult` per level; :func:`evaluation.sumo.report.write_sumo_report`
writes them as a markdown table, CSV, JSON, a per-episode CSV and a PNG figure.
``iamarl sumo-eval`` (:mod:`iamarl.sumo_eval_cli`) is the command-line front end.

Seeding: episode ``k`` of an evaluation with seed ``s`` resets the env with
:func:`evaluation.seeding.derived_seed` ``(s, k)`` (the protocol's rule), in every level,
so all levels (and two evaluations with the same arguments) start from the same
learned-car starts and goals; SUMO's traffic seed follows from it.

Per level (see :mod:`evaluation.sumo.safety` for the definitions):

* ``success``: share of episodes where every learned car reached its goal;
* ``collision_course`` / ``collision_traffic`` / ``collision_agent``: share of episodes
  where a car left the road / hit a traffic vehicle / hit the other car. An episode counts
  under every kind that happened in it (each car stops at its first collision, but one car
  can hit traffic while the other leaves the road), so the three can sum past 100 %;
  ``collision_any``: share of episodes with at least one collision of any kind (each
  episode once, so ``success + collision_any <= 1``);
  ``traffic_collisions``: collisions among traffic vehicles per episode (SUMO's count);
* ``gap_agent_m`` / ``gap_traffic_m``: mean over episodes of the smallest gap, and the
  smallest over all episodes (``..._min``);
* ``ttc_traffic_s``: median over episodes of the smallest time-to-collision with traffic
  (episodes that never closed in on a vehicle are left out); ``ttc_below_agent`` /
  ``ttc_below_traffic``: share of episodes whose smallest TTC to the other learned car / to
  a traffic vehicle fell below ``ttc_threshold_s``, and ``ttc_below``: to either;
* ``traffic_speed_mps`` / ``baseline_speed_mps``: mean traffic speed with the learned cars
  and in the same episodes without them; ``delay_imposed_s``: extra traffic delay per
  episode (vehicle-seconds) caused by the cars, ``delay_imposed_s_per_vehicle_minute``: the
  same per minute of traffic driving.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from evaluation.seeding import derived_seed
from evaluation.sumo.safety import DEFAULT_TTC_THRESHOLD, EpisodeRecorder
from simcore.batched_env import COLLISION_KINDS
from sumo_scenarios.env import SumoLaneChangeEnv
from sumo_scenarios.scenario_file import ScenarioFile


@dataclass
class LevelResult:
    """Aggregates of one traffic level (see the module docstring) and its episodes."""

    level: str
    episodes: int
    success: float
    collision_course: float
    collision_traffic: float
    collision_agent: float
    collision_any: float
    traffic_collisions: float
    gap_agent_m: float
    gap_agent_m_min: float
    gap_traffic_m: float
    gap_traffic_m_min: float
    ttc_traffic_s: float
    ttc_below: float
    ttc_below_agent: float
    ttc_below_traffic: float
    traffic_vehicles: float
    traffic_speed_mps: float
    baseline_speed_mps: float
    delay_imposed_s: float
    delay_imposed_s_per_vehicle_minute: float
    rows: list[dict[str, Any]] = field(default_factory=list, repr=False)

    def summary(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("rows")
        return out


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of evaluation episode ``episode``."""
    return derived_seed(seed, episode)


def _finite_mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _finite_min(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(min(finite)) if finite else math.nan


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def run_episode(
    env: SumoLaneChangeEnv, policies: Sequence[Any], seed: int, recorder: EpisodeRecorder
) -> dict[str, Any]:
    """One episode with deterministic policy actions; returns its row (without baseline)."""
    obs, _ = env.reset(seed=seed)
    recorder.reset()
    agents = env.possible_agents
    infos: dict[str, dict[str, Any]] = {}
    while env.agents:
        active = env.active[0].copy()
        actions = {a: policies[i].act(obs[a][None], deterministic=True)[0] for i, a in enumerate(agents)
                   if a in env.agents}  # fmt: skip
        obs, _, _, _, step_infos = env.step(actions)
        infos.update(step_infos)
        recorder.record(active)
    stats = env.traffic_stats
    m = recorder.minima
    row: dict[str, Any] = {
        "seed": seed,
        "steps": env.steps,
        "success": bool(env.reached[0].all()),
        **{f"reached_{a}": bool(env.reached[0, i]) for i, a in enumerate(agents)},
        **{f"collision_{k}": bool(env.broken[k][0].any()) for k in COLLISION_KINDS},
        "gap_agent_m": m.gap_agent_m,
        "gap_traffic_m": m.gap_traffic_m,
        "ttc_agent_s": m.ttc_agent_s,
        "ttc_traffic_s": m.ttc_traffic_s,
        "traffic_vehicles": _ratio(stats["vehicle_steps"], stats["steps"]),
        "traffic_speed_mps": _ratio(stats["speed_sum_mps"], stats["vehicle_steps"]),
        "delay_s": stats["delay_s"],
        "traffic_collisions": stats["traffic_collisions"],
        "_vehicle_steps": stats["vehicle_steps"],
        "_speed_sum": stats["speed_sum_mps"],
    }
    return row


def evaluate_level(
    scenario: ScenarioFile,
    level: str,
    policies: Sequence[Any],
    episodes: int,
    *,
    seed: int = 0,
    backend: str = "libsumo",
    cache_dir: str | None = None,
    baseline: bool = True,
    ttc_threshold_s: float = DEFAULT_TTC_THRESHOLD,
    progress: Callable[[str, int], None] | None = None,
) -> LevelResult:
    """Evaluate ``policies`` (agent-index order) for ``episodes`` episodes at one level."""
    env = SumoLaneChangeEnv(scenario, level, backend, cache_dir=cache_dir)
    dim = env.layout.size
    for policy in policies:
        expected = getattr(policy, "obs_dim", dim)
        if expected != dim:
            raise ValueError(
                f"policy {getattr(policy, 'agent_name', '?')!r} expects observations of size {expected}, the SUMO env "
                f"gives {dim} (K = {env.layout.num_others}); evaluate with the num_observed_others it was trained with"
            )
    if len(policies) != len(env.possible_agents):
        raise ValueError(f"need one policy per agent {env.possible_agents}, got {len(policies)}")
    recorder = EpisodeRecorder(env)
    has_traffic = any(scenario.inflow(level)) or (
        scenario.level(level).populate and any(scenario.per_lane(scenario.level(level).density))
    )
    rows: list[dict[str, Any]] = []
    try:
        for k in range(episodes):
            s = episode_seed(seed, k)
            row = run_episode(env, policies, s, recorder)
            row = {"level": level, "episode": k, **row}
            if baseline and has_traffic:
                base = env.traffic_baseline(s, int(row["steps"]))
                row["baseline_speed_mps"] = _ratio(base["speed_sum_mps"], base["vehicle_steps"])
                row["baseline_delay_s"] = base["delay_s"]
                row["delay_imposed_s"] = row["delay_s"] - base["delay_s"]
                row["_base_vehicle_steps"] = base["vehicle_steps"]
                row["_base_speed_sum"] = base["speed_sum_mps"]
            else:
                row.update(baseline_speed_mps=math.nan, baseline_delay_s=math.nan, delay_imposed_s=math.nan,
                           _base_vehicle_steps=0.0, _base_speed_sum=0.0)  # fmt: skip
            rows.append(row)
            if progress is not None:
                progress(level, k + 1)
    finally:
        env.close()
    return summarise_level(level, rows, ttc_threshold_s, env._step_length)


def summarise_level(
    level: str, rows: list[dict[str, Any]], ttc_threshold_s: float, step_length_s: float
) -> LevelResult:
    """Level aggregates of episode rows (see the module docstring)."""
    n = len(rows)

    def share(key: str) -> float:
        return float(np.mean([bool(r[key]) for r in rows])) if rows else math.nan

    def below(values: Sequence[float]) -> float:
        return float(np.mean([t < ttc_threshold_s for t in values])) if rows else math.nan

    vehicle_steps = sum(r["_vehicle_steps"] for r in rows)
    base_vehicle_steps = sum(r["_base_vehicle_steps"] for r in rows)
    imposed = [r["delay_imposed_s"] for r in rows]
    ttc_traffic = [r["ttc_traffic_s"] for r in rows if math.isfinite(r["ttc_traffic_s"])]
    worst_ttc = [min(r["ttc_traffic_s"], r["ttc_agent_s"]) for r in rows]
    driving_minutes = vehicle_steps * step_length_s / 60.0
    imposed_total = sum(v for v in imposed if math.isfinite(v))
    return LevelResult(
        level=level,
        episodes=n,
        success=share("success"),
        collision_course=share("collision_course"),
        collision_traffic=share("collision_traffic"),
        collision_agent=share("collision_agent"),
        collision_any=float(np.mean([any(r[f"collision_{k}"] for k in COLLISION_KINDS) for r in rows]))
        if rows else math.nan,
        traffic_collisions=float(np.mean([r["traffic_collisions"] for r in rows])) if rows else math.nan,
        gap_agent_m=_finite_mean([r["gap_agent_m"] for r in rows]),
        gap_agent_m_min=_finite_min([r["gap_agent_m"] for r in rows]),
        gap_traffic_m=_finite_mean([r["gap_traffic_m"] for r in rows]),
        gap_traffic_m_min=_finite_min([r["gap_traffic_m"] for r in rows]),
        ttc_traffic_s=float(np.median(ttc_traffic)) if ttc_traffic else math.nan,
        ttc_below=below(worst_ttc),
        ttc_below_agent=below([r["ttc_agent_s"] for r in rows]),
        ttc_below_traffic=below([r["ttc_traffic_s"] for r in rows]),
        traffic_vehicles=_finite_mean([r["traffic_vehicles"] for r in rows]),
        traffic_speed_mps=_ratio(sum(r["_speed_sum"] for r in rows), vehicle_steps),
        baseline_speed_mps=_ratio(sum(r["_base_speed_sum"] for r in rows), base_vehicle_steps),
        delay_imposed_s=_finite_mean(imposed),
        delay_imposed_s_per_vehicle_minute=(
            imposed_total / driving_minutes if driving_minutes > 0 and any(map(math.isfinite, imposed)) else math.nan
        ),
        rows=rows,
    )


def evaluate_policies(
    scenario: ScenarioFile,
    policies: Sequence[Any],
    levels: Sequence[str],
    episodes: int,
    **options: Any,
) -> list[LevelResult]:
    """:func:`evaluate_level` for each level in turn (one SUMO simulation at a time)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    for level in levels:
        scenario.level(level)  # fail early on a bad level name
    return [evaluate_level(scenario, level, policies, episodes, **options) for level in levels]
