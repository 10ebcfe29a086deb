"""``iamarl evaluate`` and ``iamarl reproduce``: their parsers and what they run.

``evaluate`` groups its runs by env and algorithm (the seeds of one table cell) and writes
``report.md``, the CSVs, ``evaluation.json`` and the figures into ``--out``. ``reproduce``
trains what is missing and then evaluates and reports everything (:mod:`iamarl.reproduce`).
What ``--help`` shows is :data:`EVALUATE_DESCRIPTION` and :data:`REPRODUCE_DESCRIPTION`
(plain text with examples); both show a :class:`simcore.progress.Progress` unless
``--no-progress``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from evaluation.compromise import SA_WORLDS
from evaluation.mixed import DEFAULT_TEAMS
from evaluation.pipeline import ALGO_ORDER, ENV_ORDER
from iamarl.distributed.cli_flags import add_backend_flags, backend_kwargs
from iamarl.reproduce import QUICK, Protocol
from trainers.runfolder import CONFIG_FILE, DONE_FILE, is_done, is_run_folder


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _common(p: argparse.ArgumentParser, episodes_default: int | None) -> None:
    p.add_argument("--episodes", type=_positive, default=episodes_default,
                   help="evaluation episodes per run and per mixed team" +
                        (f" (default {episodes_default})" if episodes_default else ""))
    p.add_argument("--mixed-teams", type=_positive, default=None,
                   help=f"mixed teams per group (default {DEFAULT_TEAMS})")
    p.add_argument("--threads", type=_positive, default=1, help="torch threads per process (default 1)")
    p.add_argument("--no-gifs", action="store_true", help="skip the GIFs (filmstrips are still drawn)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress indicator (on a terminal a bar; in a log file a line per step or per 10 %%)")


EVALUATE_DESCRIPTION = """\
Evaluate finished training runs with the paper's protocol: success and collision rates,
who reaches its goal first, the trajectory change of IATRPO runs (Fréchet distance of the
single-agent-only paths against the full ones) and teams of agents from different seeds.
The runs are grouped by environment and algorithm (the seeds of one table cell). Writes
report.md, the CSV tables, evaluation.json and the figures into --out.

examples:
  iamarl evaluate runs/R2-iatrpo-s0 runs/R2-iatrpo-s1 --episodes 1000 --out eval/R2
  iamarl evaluate runs/                    # every finished run folder below runs/
  iamarl evaluate runs/C2-traffic-iatrpo-s0 --traffic all --episodes 200   # success per traffic level

With --traffic LEVELS (comma-separated, or 'all': C2 and C2-fixed) it plays every run at each
level of the batched background traffic instead, and writes traffic_levels.md, .csv and .png.

With --cross-play it plays every ordered pair of the runs instead (run i in slot 0, run j in the
other slots; the diagonal is self-play) and writes cross_play.csv, cross_play.md and
figures/cross_play_heatmap.png (docs/cross-play.md):
  iamarl evaluate runs/C2-fixed-iatrpo-s* --cross-play --episodes 1000 --out eval/C2-fixed-xplay
With --population NAME RUN... (repeatable) those runs join the matrix labelled by their training
and NAME, e.g. "iatrpo (fresh)", so the group means keep partners of another origin apart:
  iamarl evaluate runs/C2-fixed-iatrpo+partners-s* --population fresh other/C2-fixed-*-r2 --cross-play

With --on ENV... it plays each run on those envs instead, rebuilt for their number of agents
and others (a set-based model with weights shared by every agent plays any count, e.g. one
trained on the mixture C-mix; docs/set-module.md) and writes transfer.csv and transfer.md:
  iamarl evaluate runs/C-mix-iatrpo-s* runs/C4-iatrpo-s* --on C2-fixed C3 C4 --out eval/n-agents
"""

REPRODUCE_DESCRIPTION = """\
Reproduce the paper's experiments: train every (environment, algorithm, seed) run that is
missing, then evaluate all of them and write the report (Tables I and II beside the paper,
figures, provenance). Finished runs are skipped and stopped ones resume, so rerunning the
same command after an interruption redoes nothing; --no-train only reports the runs that
have finished.

examples:
  iamarl reproduce --quick                 # the small end-to-end version (a few minutes)
  iamarl reproduce --out results/paper-reproduction --jobs 2
  iamarl reproduce --envs R2 --algos iatrpo matrpo --seeds 3 --set stage2_iterations=200
"""


def register(subparsers: Any) -> None:
    e = subparsers.add_parser("evaluate", help="evaluate trained runs: success, interaction, Fréchet, mixed agents",
                              description=EVALUATE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("runs", nargs="+", type=Path, metavar="RUN",
                   help="run folders, or folders holding run folders (searched two levels deep)")
    _common(e, 1000)
    e.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")
    e.add_argument("--out", type=Path, default=Path("evaluation"), help="output folder (default ./evaluation)")
    e.add_argument("--jobs", type=_positive, default=1, help="worker processes, one (env, algo) group each")
    e.add_argument("--sa-world", choices=SA_WORLDS, default="solo",
                   help="where the SA-only replay of the trajectory change runs (default solo)")
    e.add_argument("--no-frechet", action="store_true", help="skip the trajectory change (IATRPO runs)")
    e.add_argument("--no-mixed", action="store_true", help="skip the mixed-seed teams")
    e.add_argument("--no-figures", action="store_true", help="skip figures, filmstrips and GIFs")
    e.add_argument("--traffic", metavar="LEVELS", default=None,
                   help="instead: success per level of the batched traffic (comma-separated levels, or 'all'; "
                        "lane-change runs)")
    e.add_argument("--sumo", action="store_true",
                   help="with --traffic: the same runs and levels in SUMO too (each run's trained observation; "
                        "--sumo-episodes per level), the table with the sim-to-sim gap, SUMO dashed in the figure")
    e.add_argument("--sumo-episodes", type=_positive, default=None,
                   help="SUMO episodes per run and level (default: --episodes, or 200)")
    e.add_argument("--on", nargs="+", metavar="ENV", default=None,
                   help="instead: play each run on these envs, rebuilt for their agents and others (a set-based "
                        "model with shared weights plays any count; a fixed-size one only its own): transfer.csv "
                        "and transfer.md, the success per run and env (default 1000 episodes)")
    e.add_argument("--on-set", dest="on_set", action="append", default=[], metavar="KEY=VALUE",
                   help="with --on: env config overrides of the target envs (repeatable), e.g. lanes=5")
    e.add_argument("--film", action="store_true",
                   help="with --on: a filmstrip (and GIF) of one episode of the first run on each target env")
    e.add_argument("--cross-play", action="store_true",
                   help="instead: the cross-play matrix of the runs (one env; any algorithms): each run in slot 0 "
                        "against each run in the other slots, cross_play.csv, .md and a heatmap (default 1000 "
                        "episodes per cell)")
    e.add_argument("--population", nargs="+", action="append", default=[], metavar="NAME RUN",
                   help="with --cross-play: a named population of further runs (repeatable: NAME then its run "
                        "folders), labelled by their training and NAME in the matrix and its group means")
    e.set_defaults(func=run_evaluate)

    r = subparsers.add_parser("reproduce", help="train, evaluate and report the paper's experiments",
                              description=REPRODUCE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("--quick", action="store_true",
                   help="small version: C2-fixed and R2, IATRPO, 2 seeds, shortened budgets (80 + 120 "
                        "iterations), 200 episodes")
    r.add_argument("--out", type=Path, default=None,
                   help="report folder (default reports/paper-reproduction, or reports/quick with --quick)")
    r.add_argument("--jobs", type=_positive, default=None, help="parallel processes (default: the CPU count)")
    r.add_argument("--envs", nargs="+", choices=ENV_ORDER, default=None, help="environments (default: all four)")
    r.add_argument("--algos", nargs="+", choices=ALGO_ORDER, default=None, help="algorithms (default: all three)")
    r.add_argument("--seeds", type=_positive, default=None, help="training seeds 0..N-1 (default 5)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="trainer config override for every run (repeatable), e.g. stage2_iterations=200")
    r.add_argument("--no-train", action="store_true",
                   help="train nothing: report the protocol's finished runs and list the missing ones")
    _common(r, None)
    add_backend_flags(r)
    r.set_defaults(func=run_reproduce)


def find_runs(paths: list[Path]) -> list[Path]:
    """Run folders (with ``config.toml``) among ``paths`` and up to two levels below them."""
    found: list[Path] = []
    for path in paths:
        if is_run_folder(path):
            found.append(path)
            continue
        if not path.is_dir():
            raise FileNotFoundError(f"{str(path)!r} is neither a run folder nor a folder of run folders")
        patterns = (f"*/{CONFIG_FILE}", f"*/*/{CONFIG_FILE}")
        below = sorted({p.parent for pattern in patterns for p in path.glob(pattern)})
        if not below:
            raise FileNotFoundError(f"no run folder (with config.toml) in or below {str(path)!r}")
        found += below
    return list(dict.fromkeys(found))


def traffic_levels_of(env_name: str, spec: str) -> tuple[list[str], dict[str, float]]:
    """The levels of ``spec`` ('all' or comma-separated) of the env's scenario file, and their
    mean density over the lanes (vehicles per km and lane); a named error for an unknown one."""
    from lanechange.scenario import shipped_traffic
    from simcore.registry import make_scenario

    lanes = getattr(getattr(make_scenario(env_name), "config", None), "lanes", None)
    if lanes is None:
        raise ValueError(f"--traffic: {env_name!r} has no traffic levels (the lane change, C2 and C2-fixed, has)")
    traffic = shipped_traffic(env_name, lanes)
    available = list(traffic.level_names)
    levels = available if spec == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    unknown = [level for level in levels if level not in available]
    if unknown or not levels:
        raise ValueError(f"--traffic {spec!r}: unknown level(s) {unknown}; choose from {available} or 'all'")
    densities = {level: float(sum(traffic.level(level).density) / len(traffic.level(level).density))
                 for level in levels}
    return levels, densities


def sumo_rows(runs: list[Any], dirs: list[Path], levels: list[str], episodes: int, seed: int, out: Path, *,
              progress: bool) -> list[dict[str, Any]]:
    """Each run's SUMO results at ``levels`` (as ``iamarl sumo-eval`` with its defaults) as traffic-level
    rows; each run's full SUMO report (collisions, gaps, TTC, imposed delay) in ``out/sumo/<k>-<run>/``."""
    from evaluation.sumo.levels import evaluate_policies
    from evaluation.sumo.report import write_sumo_report
    from evaluation.sumo.safety import DEFAULT_TTC_THRESHOLD
    from evaluation.traffic_levels import sumo_level_rows
    from iamarl.sumo_eval_cli import report_meta, run_scenario
    from simcore.progress import Progress

    rows: list[dict[str, Any]] = []
    bar = Progress(len(runs) * len(levels) * episodes, desc="sumo", unit="episodes", enabled=progress)
    try:
        for k, (run, run_dir) in enumerate(zip(runs, dirs, strict=True)):
            scenario = run_scenario(run, run_dir)
            results = evaluate_policies(scenario, run.policies, levels, episodes, seed=seed,
                                        progress=lambda level, done: bar.update(status=f"{level} {done}/{episodes}"))
            rows += sumo_level_rows(run, results)
            meta = report_meta(run_dir, scenario, "libsumo", seed, episodes)
            write_sumo_report(results, out / "sumo" / f"{k + 1:02d}-{run_dir.name}",  # runs of one name apart
                              title=f"SUMO evaluation of {run_dir}",
                              ttc_threshold_s=DEFAULT_TTC_THRESHOLD, meta=meta)
    finally:
        bar.close()
    return rows


def run_traffic_levels(args: argparse.Namespace, dirs: list[Path]) -> int:
    """``iamarl evaluate --traffic``: success per traffic level of the batched traffic."""
    import torch

    from evaluation.traffic_levels import summary_table, traffic_level_rows, write_traffic_levels
    from trainers.policy import load_run

    torch.set_num_threads(args.threads)
    runs = [load_run(d) for d in dirs]
    envs = sorted({run.env_name for run in runs})
    if len(envs) != 1:
        raise ValueError(f"--traffic evaluates runs of one env at a time; got {envs}")
    levels, densities = traffic_levels_of(envs[0], args.traffic)
    rows = traffic_level_rows(runs, levels, args.episodes or 200, seed=args.seed)
    if args.sumo:
        rows += sumo_rows(runs, dirs, levels, args.sumo_episodes or args.episodes or 200, args.seed, args.out,
                          progress=not args.no_progress)
    paths = write_traffic_levels(rows, levels, densities, args.out)
    print("\n".join(summary_table(rows, levels)))
    for kind, path in paths.items():
        print(f"{kind:>9}: {path}", file=sys.stderr)
    return 0


def populations(given: list[list[str]]) -> list[tuple[str, list[Path]]]:
    """The ``--population NAME RUN...`` groups: each name with its run folders (:func:`find_runs`);
    a group without runs, an empty name or a name given twice is a named error."""
    named: list[tuple[str, list[Path]]] = []
    for group in given:
        name, members = group[0].strip(), group[1:]
        if not name:
            raise ValueError("--population needs a name before its runs, got an empty one")
        if not members:
            raise ValueError(f"--population {name} names no runs: give NAME, then its run folders")
        if name in (n for n, _ in named):
            raise ValueError(f"--population {name} is given twice; name each population once")
        named.append((name, find_runs([Path(m) for m in members])))
    return named


def run_cross_play(args: argparse.Namespace, dirs: list[Path], tags: list[str]) -> int:
    """``iamarl evaluate --cross-play``: the cross-play matrix of the runs (:mod:`evaluation.cross_play`);
    ``tags``: what each run's label gets after its training's (a population's name, or nothing)."""
    import torch

    from evaluation.cross_play import cross_play, paper_mixed, summary_lines, write_cross_play
    from evaluation.report import PAPER_TABLE_II
    from simcore.progress import Progress
    from trainers.algorithms import get_algorithm
    from trainers.policy import load_run
    from trainers.runfolder import read_config

    torch.set_num_threads(args.threads)
    runs = [load_run(d) for d in dirs]
    configs = [read_config(d) for d in dirs]
    # iatrpo+partners apart from iatrpo, a population apart from the rest
    algos = [get_algorithm(c.algo).label(c) + tag for c, tag in zip(configs, tags, strict=True)]
    bar = Progress(len(runs) ** 2, unit="cell", enabled=not args.no_progress)
    try:
        matrix, _ = cross_play(runs, args.episodes, seed=args.seed, progress=lambda s: bar.update(status=s),
                               algos=algos)
    finally:
        bar.close()
    mixed = paper_mixed(matrix, runs, count=args.mixed_teams or DEFAULT_TEAMS)
    paper = PAPER_TABLE_II.get(matrix.env_name, {}).get(matrix.algos[0]) if matrix.one_algorithm else None
    command = shlex.join(["iamarl", "evaluate", *_argv_after("evaluate")])
    paths = write_cross_play(matrix, args.out, mixed, paper, figure=not args.no_figures, command=command)
    print("\n".join(summary_lines(matrix, mixed, paper)))
    for kind, path in paths.items():
        print(f"{kind:>10}: {path}", file=sys.stderr)
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from evaluation.pipeline import write_outputs
    from evaluation.report import success_tables, write_report
    from iamarl.reproduce import evaluate_dirs

    start = time.perf_counter()
    if (args.sumo or args.sumo_episodes) and args.traffic is None:
        raise ValueError("--sumo and --sumo-episodes evaluate traffic levels: give --traffic LEVELS too")
    dirs = find_runs(args.runs)
    if args.population and not args.cross_play:
        raise ValueError("--population names runs of a cross-play matrix: give --cross-play too")
    named = populations(args.population)
    tags = [""] * len(dirs) + [f" ({name})" for name, members in named for _ in members]
    dirs += [d for _, members in named for d in members]
    unfinished = [str(d) for d in dirs if not is_done(d)]
    if unfinished:
        raise FileNotFoundError(f"unfinished runs (no {DONE_FILE}): {unfinished}; finish them with "
                                "`iamarl train --run-dir RUN --resume` or leave them out")
    if args.traffic is not None:
        return run_traffic_levels(args, dirs)
    if args.cross_play:
        return run_cross_play(args, dirs, tags)
    if args.on:
        from iamarl.transfer_cli import run_transfer

        return run_transfer(args, dirs, shlex.join(["iamarl", "evaluate", *_argv_after("evaluate")]))
    evaluation = evaluate_dirs(
        dirs, workers=args.jobs, threads=args.threads, episodes=args.episodes, seed=args.seed,
        frechet=not args.no_frechet, mixed=not args.no_mixed, mixed_count=args.mixed_teams or DEFAULT_TEAMS,
        sa_world=args.sa_world, progress=not args.no_progress)
    import torch

    torch.set_num_threads(args.threads)
    written = write_outputs(evaluation, args.out, figures=not args.no_figures, films=not args.no_figures,
                            gifs=not args.no_gifs)
    provenance = {"command": shlex.join(["iamarl", "evaluate", *_argv_after("evaluate")]),
                  "total wall time": f"{time.perf_counter() - start:.0f} s"}
    report = write_report(evaluation, args.out / "report.md", figures=written["figures"], tables=written["tables"],
                          provenance=provenance)
    print("\n".join(success_tables(evaluation)))
    print(f"\nreport: {report}", file=sys.stderr)
    return 0


def protocol_from_args(args: argparse.Namespace) -> Protocol:
    from trainers.config import parse_overrides

    base = QUICK if args.quick else Protocol()
    changes: dict[str, Any] = {}
    if args.envs:
        changes["envs"] = tuple(args.envs)
    if args.algos:
        changes["algos"] = tuple(args.algos)
    for name in ("seeds", "episodes", "mixed_teams"):
        if getattr(args, name) is not None:
            changes[name] = getattr(args, name)
    if args.overrides:
        changes["overrides"] = {**base.overrides, **parse_overrides(args.overrides)}
    changes["threads"] = args.threads
    if args.no_gifs:
        changes["gifs"] = False
    return replace(base, **changes)


def run_reproduce(args: argparse.Namespace) -> int:
    from iamarl.reproduce import reproduce

    try:
        protocol = protocol_from_args(args)
        out = args.out or Path("reports") / ("quick" if args.quick else "paper-reproduction")
        command = shlex.join(["iamarl", "reproduce", *_argv_after("reproduce")])
        report, failures = reproduce(protocol, out, workers=args.jobs, command=command, train=not args.no_train,
                                     title="Paper reproduction (quick)" if args.quick else "Paper reproduction",
                                     progress=not args.no_progress, **backend_kwargs(args))
    except KeyboardInterrupt:  # user errors are printed by trainers.cli.run (one line, exit code 2)
        print("\ninterrupted; rerun the same command to continue (finished runs are kept)", file=sys.stderr)
        return 130
    print(report)
    if failures:
        print(f"iamarl reproduce: {len(failures)} run(s) failed: {sorted(failures)}", file=sys.stderr)
        return 1
    return 0


def _argv_after(word: str) -> list[str]:
    argv = sys.argv[1:]
    return argv[argv.index(word) + 1:] if word in argv else []
