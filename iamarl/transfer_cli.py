"""``iamarl evaluate RUN... --on ENV [ENV ...]``: each run played on other envs (:mod:`evaluation.transfer`).

A run is rebuilt for each target env's number of agents and of observed others
(:func:`trainers.policy.load_run` with ``num_agents`` / ``num_others``): a set-based model
with weights shared by every agent (``ma_module = "deepsets"`` or ``"attention"``,
``share_agents = true``) plays any count; a fixed-size one only its own, and its other
targets are left out of the table with the reason (the loader's named error). The target
env is built with the run's own env config (so ``C-mix``'s settings reach C2-fixed, C3
and C4 alike) and then ``--on-set KEY=VALUE`` on top (e.g. five cars on five lanes:
``--on C4 --on-set lanes=5 --on-set 'cars=[...]'``; the table names the changed keys).
It lives in the application because it loads run folders, which the evaluation layer does not.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from evaluation.files import read_csv_columns, to_floats
from evaluation.transfer import TransferRow, transfer_row, transfer_table, write_transfer
from simcore.config import deep_merge
from trainers.config import TrainConfig, parse_overrides


def _label(config: TrainConfig) -> str:
    """``algo, ma_module[, shared]`` of a run config (the training's name in the table)."""
    return f"{config.algo}, {config.ma_module}" + (", shared" if config.share_agents else "")


def _env_label(env: str, extra: dict[str, object]) -> str:
    """The target's name in the table: the env, and the config keys ``--on-set`` changed."""
    return f"{env} with {', '.join(sorted(extra))}" if extra else env


def _train_seconds(run_dir: Path) -> float:
    cols = read_csv_columns(run_dir / "metrics.csv")
    wall = to_floats(cols.get("wall_time", ["nan"]))
    return float(wall[-1]) if wall else float("nan")


def run_transfer(args: argparse.Namespace, dirs: list[Path], command: str) -> int:
    import torch

    from simcore.registry import ENVIRONMENTS, make_scenario
    from trainers.model_spec import ResizeError
    from trainers.policy import load_run
    from trainers.runfolder import read_config

    unknown = [env for env in args.on if env not in ENVIRONMENTS]
    if unknown:
        raise ValueError(f"--on: unknown envs {unknown}; choose from {sorted(ENVIRONMENTS)}")
    torch.set_num_threads(args.threads)
    episodes = args.episodes or 1000
    extra = parse_overrides(args.on_set)
    rows: list[TransferRow] = []
    for run_dir in dirs:
        config = read_config(run_dir)
        label, seconds = _label(config), _train_seconds(run_dir)
        for env in args.on:
            target = make_scenario(env, **deep_merge(dict(config.env_config), extra))
            others = target.num_agents - 1 if target.num_observed_others is None else target.num_observed_others
            try:
                run = load_run(run_dir, num_agents=target.num_agents, num_others=others)
            except ResizeError as error:
                rows.append(TransferRow(run_dir.name, config.env, label, config.seed, _env_label(env, extra),
                                        target.num_agents, episodes, None, seconds, note=str(error)))
                continue
            played = replace(run, env_name=env, env_config=deep_merge(dict(run.env_config), extra))
            row = transfer_row(played, config.env, label, seconds, episodes, args.seed, run_dir.name,
                               env_label=_env_label(env, extra))
            if args.film and run_dir == dirs[0]:  # one episode per target env, of the first run
                from evaluation.films import save_episode_pictures

                stem = args.out / "films" / f"{run_dir.name}-on-{env}"
                stem.parent.mkdir(parents=True, exist_ok=True)
                films, film_seed, success = save_episode_pictures(target, played.policies, stem, seed=args.seed,
                                                                  gif=not args.no_gifs)
                print(f"film {run_dir.name} on {env}: episode seed {film_seed} "
                      f"({'success' if success else 'no success in 10 seeds'}) -> {films[0]}", file=sys.stderr)
            rows.append(row)
            print(f"{run_dir.name} on {env}: success {100 * row.metrics['success']:.1f} %"  # type: ignore[index]
                  , file=sys.stderr)
    paths = write_transfer(rows, args.out, command, episodes, args.seed)
    print("\n".join(transfer_table(rows)))
    for kind, path in paths.items():
        print(f"{kind:>10}: {path}", file=sys.stderr)
    return 0

