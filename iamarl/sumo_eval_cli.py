"""``iamarl sumo-eval``: a trained lane-change run's final policies in SUMO traffic.

``iamarl sumo-eval RUN --traffic medium --episodes 200`` loads the run's final policies
(``trainers.policy.load_run``, imported only here), builds the run's scenario (the shipped
scenario file of its env, ``C2``, ``C2-fixed``, ``C3`` or ``C4``, with the run's ``env_config``
applied; or ``--scenario FILE``, checked against the run: :func:`run_scenario`) and evaluates them at each traffic level
(:mod:`evaluation.sumo.levels`). ``--traffic all`` sweeps every level of the file;
``--traffic light,heavy`` picks some. Results go to ``RUN/sumo_eval/`` (or ``--out``):
``sumo_eval.md`` (printed too), ``.csv``, ``.json``, ``sumo_eval_episodes.csv`` and the
figure ``sumo_eval.png``.

The SUMO network itself is ``iamarl sumo-net`` (:mod:`sumo_scenarios.cli`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from evaluation.sumo.safety import DEFAULT_TTC_THRESHOLD
from simcore.progress import Progress
from sumo_scenarios.cli import fail


def _load_run(run_dir: str) -> Any:
    """The trained run (lazy import: the trainer stack loads only for this command)."""
    from trainers.policy import load_run

    return load_run(run_dir)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sumo-eval",
        help="evaluate trained lane-change policies in SUMO traffic",
        description="Run a trained lane-change run's (C2, C2-fixed, C3, C4, merge) final policies in SUMO background "
        "traffic and report success, collisions by kind, minimum gap and time-to-collision, traffic speed and the "
        "delay the learned cars impose, per traffic level (table + plots).",
    )
    p.add_argument("run", help="run folder (as written by `iamarl train`)")
    p.add_argument(
        "--traffic", default="medium", help="traffic level, comma-separated levels, or 'all' (default: medium)"
    )
    p.add_argument("--episodes", type=int, default=200, help="episodes per level (default: 200)")
    p.add_argument("--scenario", default=None, help="scenario name or .toml file (default: the run's env)")
    p.add_argument("--backend", choices=("libsumo", "traci"), default="libsumo",
                   help="how to drive SUMO: libsumo (in this process, fast) or traci (a sumo process over a "
                        "socket, e.g. to watch it in sumo-gui) (default: libsumo)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (episode starts and SUMO seeds)")
    p.add_argument("--out", default=None, help="output folder (default: RUN/sumo_eval)")
    p.add_argument("--ttc-threshold", type=float, default=DEFAULT_TTC_THRESHOLD,
                   help=f"TTC conflict threshold in s (default: {DEFAULT_TTC_THRESHOLD})")
    p.add_argument("--no-baseline", action="store_true", help="skip the no-learned-cars replay (no imposed delay)")
    p.add_argument("--cache-dir", default=None, help="SUMO network cache (default: $IAMARL_SUMO_CACHE, else "
                        "$XDG_CACHE_HOME/iamarl/sumo, else ~/.cache/iamarl/sumo)")
    p.add_argument("--allow-scenario-mismatch", action="store_true",
                   help="evaluate even if the scenario's road, goals or observation differ from the run's (a "
                        "warning names them; another number of cars or observation size stays an error)")
    p.add_argument("--film", metavar="LEVEL", default=None,
                   help="also film one episode at this level (the first successful of 10 seeds from --seed): "
                        "OUT/sumo-LEVEL-filmstrip.png and OUT/sumo-LEVEL.gif, drawn from the SUMO states")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress indicator (on a terminal a bar; in a log file a line per 10 %% of the episodes)")
    p.set_defaults(func=sumo_eval_main)


def _levels(spec: str, available: tuple[str, ...]) -> list[str]:
    if spec == "all":
        return list(available)
    levels = [s.strip() for s in spec.split(",") if s.strip()]
    unknown = [s for s in levels if s not in available]
    if unknown or not levels:
        raise ValueError(f"--traffic {spec!r}: unknown level(s) {unknown}; choose from {list(available)} or 'all'")
    return levels


def sumo_overrides(env_config: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario-file overrides that give SUMO the observation a run was trained with.

    A run's env config holds lane-change fields. The batched-traffic ones map as follows:
    ``observe_traffic`` becomes the file's ``traffic.observe`` (the cars see SUMO's vehicles
    among their K nearest, as they saw the batched traffic). ``traffic`` (the level it trained
    in), ``traffic_capacity`` (its batched slots) and ``learned_car_lanes`` (how the batched
    traffic saw the cars) are not used: SUMO's levels come from ``--traffic``, its slots from
    the SUMO host, and the lanes in which SUMO's vehicles see a car from SUMO's own lane model
    (the file's ``sumo.lateral_resolution``). Every other field passes through as it is.
    """
    config = dict(env_config)
    config.pop("traffic", None)
    config.pop("traffic_capacity", None)
    config.pop("learned_car_lanes", None)
    observe = config.pop("observe_traffic", None)
    if observe is not None:
        config["traffic"] = {"observe": bool(observe)}
    return config


MATCHED_FIELDS = ("variant", "agent_names", "car_list", "lanes", "lane_width", "road_length", "road_segments",
                  "curvature", "goal_inset",
                  "fixed_goal_lanes", "kinematics", "shape", "observed_others", "observation_radius", "agent_slots",
                  "observe_traffic")
"""What a SUMO scenario must share with the run's training env: the cars (their number and
names, start and goal lanes), the road, the goals, the car model and the observation layout
(K, the radius, the agent slots and whether traffic is observed). Attributes of
``LaneChangeConfig`` (``agent_names``, ``car_list``, ``road_segments`` and ``observed_others``
are its derived properties), except ``observe_traffic``, compared as :func:`observes_traffic` resolves it."""



def blocking_mismatches(trained: Any, scenario: Any) -> list[str]:
    """The differences ``--allow-scenario-mismatch`` cannot allow: the run's policies cannot
    drive another number of cars, nor read another observation size (K)."""
    out = []
    if len(trained.agent_names) != len(scenario.agent_names):
        out.append(f"{len(trained.agent_names)} cars trained, {len(scenario.agent_names)} in the scenario")
    if trained.observed_others != scenario.observed_others:
        out.append(f"num_observed_others (K): trained {trained.observed_others}, scenario {scenario.observed_others}")
    return out

FIELD_LABELS = {"observed_others": "num_observed_others (K)", "car_list": "cars", "agent_names": "agents",
                "observe_traffic": "traffic.observe", "road_segments": "road.segments"}
"""How a difference names a field (the config field, or the scenario file's key)."""

_ROAD_KEYS = {"lanes": "lanes", "lane_width": "lane_width", "length": "road_length", "segments": "segments",
              "curvature": "curvature"}
_CONFIG_FIELDS = frozenset({"cars", "num_observed_others", "segments"})
"""The config fields behind the derived :data:`MATCHED_FIELDS` ``car_list``, ``observed_others``
and ``road_segments``."""


def observes_traffic(config: Any, file_observe: bool | None = None) -> bool:
    """Whether the cars of a lane-change config see traffic: ``observe_traffic``, or when that
    is None, ``file_observe`` (a scenario file's ``traffic.observe``), or the variant's shipped
    file's."""
    if config.observe_traffic is not None:
        return bool(config.observe_traffic)
    if file_observe is not None:
        return bool(file_observe)
    from lanechange.scenario import shipped_traffic

    return bool(shipped_traffic(config.variant, config.lanes).options.observe)


def _value(config: Any, name: str, observe: bool | None) -> Any:
    return observes_traffic(config, observe) if name == "observe_traffic" else getattr(config, name)


def scenario_mismatches(trained: Any, scenario: Any, *, scenario_observe: bool | None = None) -> list[str]:
    """``"field: trained X, scenario Y"`` for every :data:`MATCHED_FIELDS` field that differs
    between the run's training config and the scenario file's (both ``LaneChangeConfig``;
    ``scenario_observe``: the file's ``traffic.observe``)."""
    out = []
    for name in MATCHED_FIELDS:
        before, after = _value(trained, name, None), _value(scenario, name, scenario_observe)
        if name == "road_segments" and len(before) == len(after) == 1:
            continue  # roads of one segment: their lanes and road_length say it
        if before != after:
            if name == "agent_names":
                out.append(f"agents: trained {len(before)} {list(before)}, scenario {len(after)} {list(after)}")
            elif name == "car_list":
                def lanes(cars: Any) -> str:
                    return ", ".join(f"{c.name} {c.start_lane} -> {c.goal_lane}" for c in cars) or "C2's random"
                out.append(f"cars: trained [{lanes(before)}], scenario [{lanes(after)}]")
            elif name == "road_segments":
                def road(segments: Any) -> str:
                    return ", ".join(f"{s.length:g} x {s.lanes} lanes" for s in segments)
                out.append(f"road.segments: trained [{road(before)}], scenario [{road(after)}]")
            else:
                out.append(f"{FIELD_LABELS.get(name, name)}: trained {before!r}, scenario {after!r}")
    return out


def stated_fields(table: Mapping[str, Any]) -> set[str]:
    """The lane-change fields a raw scenario table states itself (``[road]`` lane keys under
    their config names, ``[agents]`` keys (format 2: ``[learned]`` keys, and ``cars`` and
    ``variant`` for the ``[[agents]]`` list; a stated ``variant`` states its cars too), and
    ``observe_traffic`` for ``traffic.observe``)."""
    def part(key: str) -> Mapping[str, Any]:
        value = table.get(key)
        return value if isinstance(value, Mapping) else {}

    road, agents, traffic = part("road"), {**part("agents"), **part("learned")}, part("traffic")
    stated = {_ROAD_KEYS[k] for k in road if k in _ROAD_KEYS} | set(agents)
    if isinstance(table.get("agents"), list):  # format 2: the list of cars
        stated |= {"cars", "variant"}
    if "variant" in stated:  # a variant brings its own cars (and, the merge, its road)
        stated |= {"cars", "segments"}
    if "observe" in traffic:
        stated.add("observe_traffic")
    return stated


def run_scenario(run: Any, run_dir: str | Path, scenario_name: str | None = None, *,
                 allow_mismatch: bool = False) -> Any:
    """The SUMO scenario file (``scenario_name``, default the run's env) with the observation
    the run was trained with (:func:`sumo_overrides`); a ``ValueError`` naming every
    :data:`MATCHED_FIELDS` difference (with ``allow_mismatch`` a warning on stderr instead,
    except for :func:`blocking_mismatches`, which stay errors).

    The run's env config applies to the run's own scenario as it is. A file given by name
    keeps what it states itself: a road, car or observation field the run's config would
    override is compared instead (so a five-lane file is not quietly made a four-lane road)."""
    from lanechange import make_scenario as make_lane_change
    from lanechange.scenario import LaneChangeScenario
    from sumo_scenarios.scenario_file import load_scenario, read_scenario_table

    overrides = sumo_overrides(run.env_config)
    if scenario_name is not None:
        stated = stated_fields(read_scenario_table(scenario_name)[0]) & (set(MATCHED_FIELDS) | _CONFIG_FIELDS)
        keep = {k: v for k, v in overrides.items() if k not in stated and k != "traffic"}
        if "observe_traffic" not in stated and "traffic" in overrides:
            keep["traffic"] = overrides["traffic"]
        overrides = keep
    scenario = load_scenario(scenario_name or run.env_name, overrides)
    trained_on = make_lane_change(run.env_name, **{k: v for k, v in run.env_config.items() if k != "traffic"})
    if not isinstance(trained_on, LaneChangeScenario):
        raise ValueError(f"run {str(run_dir)!r} was trained on the mixture {run.env_name!r}; SUMO evaluates one "
                         "lane change (C2, C2-fixed, C3, C4, merge), and a mixture run's policies are not yet rebuilt "
                         "for one")
    trained = trained_on.config
    differences = scenario_mismatches(trained, scenario.lane_change, scenario_observe=scenario.traffic.observe)
    if differences:
        said = (f"scenario {scenario.name!r} differs from the road and cars run {str(run_dir)!r} was trained on: "
                + "; ".join(differences))
        blocking = blocking_mismatches(trained, scenario.lane_change)
        if blocking:
            raise ValueError(said + " (the run's policies cannot drive these cars: "
                             + "; ".join(blocking) + ", which --allow-scenario-mismatch does not allow)")
        if not allow_mismatch:
            raise ValueError(said + " (pass --allow-scenario-mismatch to evaluate anyway)")
        print(f"warning: {said}", file=sys.stderr)
    return scenario


def report_meta(run_dir: str | Path, scenario: Any, backend: str, seed: int, episodes: int) -> dict[str, Any]:
    """What a SUMO report records of its evaluation: run, scenario and its hash, backend, seed, episodes."""
    return {"run": str(run_dir), "scenario": scenario.name, "scenario_hash": scenario.content_hash(),
            "backend": backend, "seed": seed, "episodes": episodes}


def film_sumo_episode(scenario: Any, level: str, policies: Any, out_dir: Path, seed: int, *, backend: str,
                      cache_dir: str | None) -> tuple[list[Path], int, bool]:
    """A filmstrip and GIF of one SUMO episode at ``level`` (:func:`evaluation.films.film_episode`)."""
    from evaluation.films import film_episode
    from sumo_scenarios.env import SumoLaneChangeEnv

    def make_view(mode: str | None) -> Any:
        return SumoLaneChangeEnv(scenario, level, backend, cache_dir=cache_dir, render_mode=mode)

    dt = scenario.lanechange_scenario().kinematics.dt
    return film_episode(make_view, policies, out_dir / f"sumo-{level}", dt, seed=seed)


def sumo_eval_main(args: argparse.Namespace) -> int:
    from evaluation.sumo.levels import evaluate_policies
    from evaluation.sumo.report import write_sumo_report
    from sumo_scenarios.backend import SumoError
    from sumo_scenarios.scenario_file import ScenarioFileError, shipped_scenarios

    if args.episodes < 1:
        return fail(f"--episodes must be >= 1, got {args.episodes}")
    if args.ttc_threshold <= 0:
        return fail(f"--ttc-threshold must be > 0, got {args.ttc_threshold}")
    try:
        run = _load_run(args.run)
    except (OSError, RuntimeError, ValueError) as error:
        return fail(str(error))
    if args.scenario is None and run.env_name not in shipped_scenarios():
        return fail(f"sumo-eval evaluates lane-change runs of an env with a shipped SUMO scenario "
                    f"({', '.join(shipped_scenarios())}); this run is {run.env_name!r} (or pass --scenario FILE)")
    try:
        scenario = run_scenario(run, args.run, args.scenario, allow_mismatch=args.allow_scenario_mismatch)
        levels = _levels(args.traffic, scenario.level_names)
        if args.film is not None:
            _levels(args.film, scenario.level_names)  # an unknown --film level fails before anything runs
    except (ScenarioFileError, ValueError, FileNotFoundError) as error:
        return fail(str(error))
    out_dir = Path(args.out) if args.out else Path(args.run) / "sumo_eval"
    bar = Progress(len(levels) * args.episodes, desc="sumo-eval", unit="episodes", enabled=not args.no_progress)
    try:
        results = evaluate_policies(
            scenario, run.policies, levels, args.episodes, seed=args.seed, backend=args.backend,
            cache_dir=args.cache_dir, baseline=not args.no_baseline, ttc_threshold_s=args.ttc_threshold,
            progress=lambda level, done: bar.update(status=f"{level} {done}/{args.episodes}"),
        )  # fmt: skip
    except (SumoError, ValueError) as error:
        return fail(str(error))
    finally:
        bar.close()
    title = f"SUMO evaluation of {Path(args.run).name} ({getattr(run, 'algo', '?')}, {scenario.name})"
    meta = report_meta(args.run, scenario, args.backend, args.seed, args.episodes)
    paths = write_sumo_report(results, out_dir, title=title, ttc_threshold_s=args.ttc_threshold, meta=meta)
    if args.film is not None:
        film_paths, film_seed, success = film_sumo_episode(scenario, args.film, run.policies, out_dir, args.seed,
                                                           backend=args.backend, cache_dir=args.cache_dir)
        outcome = "succeeds" if success else "no success in 10 seeds; the last one drawn"
        print(f"film: seed {film_seed} ({outcome})", file=sys.stderr)
        paths.update({f"film {i}": path for i, path in enumerate(film_paths)})
    print(paths["markdown"].read_text(encoding="utf-8"))
    for kind, path in paths.items():
        print(f"{kind:>9}: {path}")
    return 0
