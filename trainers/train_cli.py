"""``iamarl train``: train one algorithm on one env with one seed into a run folder.

Examples::

    iamarl train --env C2-fixed --algo iatrpo --seed 0
    iamarl train --env R2 --algo matrpo --seed 1 --config trainers/configs/R2-matrpo.toml --set iterations=50
    iamarl train --run-dir runs/R2-iatrpo-s0 --resume          # continue a stopped run

Without ``--config`` the tuned file ``trainers/configs/<env>-<algo>.toml`` is used when it exists.
``--set key=value`` (repeatable) overrides single fields, by their flat name
(``max_kl=0.02``) or their section (``trpo.max_kl=0.02``); dotted keys reach into tables,
e.g. ``env_config.max_steps=300`` or ``env.config.max_steps=300``; unknown keys are errors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from simcore.registry import ENVIRONMENTS
from trainers.algorithms import ALGORITHMS

DESCRIPTION = """\
Train one algorithm (IATRPO, MATRPO or independent TRPO) on one environment with one seed
into a run folder: config.toml, metrics.csv, curves.png (success, return and episode length
per iteration), TensorBoard events in tb/ (unless tensorboard=false), checkpoints and the
final policy.

Without --config the tuned file trainers/configs/<env>-<algo>.toml is used when it exists.
--traffic LEVEL (C2, C2-fixed) trains in the batched background traffic of that level of the
env's scenario file, with the tuned file trainers/configs/<env>-traffic-<algo>.toml (cars that
see the traffic); it sets env_config.traffic = LEVEL.
--teacher (IATRPO, with --traffic) first fits stage 2's multi-agent module to the scripted
gap-acceptance driver by DAgger (stage2_teacher; trainers/imitation.py), then trains it with TRPO,
with the tuned file trainers/configs/<env>-traffic-teacher-iatrpo.toml.
--partners (IATRPO) trains the partner-robust stage 2 of trainers/configs/<env>-partners-iatrpo.toml:
the multi-agent module learns with frozen partners drawn from a population of finished runs
(docs/cross-play.md); run it from the repository root, where the population's folders are.
--symmetric (IATRPO) trains one policy for every agent, each agent in its own frame (a mirror
or a half turn), with trainers/configs/<env>-symmetric-iatrpo.toml: the agents cannot tell their
slots apart, so no seed can settle on "the bottom car goes first" (docs/cross-play.md);
with --partners too, trainers/configs/<env>-symmetric-partners-iatrpo.toml (symmetric partners).
--set key=value (repeatable) overrides single fields, by their flat name (max_kl=0.02)
or their section (trpo.max_kl=0.02); dotted keys reach into tables, e.g.
env_config.max_steps=300 or env.config.max_steps=300; unknown keys are errors.

examples:
  iamarl train --env C2-fixed --algo iatrpo --seed 0
  iamarl train --env R2 --algo matrpo --seed 1 --config trainers/configs/R2-matrpo.toml --set iterations=50
  iamarl train --env C2 --algo iatrpo --traffic medium        # -> runs/C2-traffic-iatrpo-s0
  iamarl train --env C2-fixed --algo iatrpo --traffic medium --teacher  # -> runs/C2-fixed-traffic-iatrpo+teacher-s0
  iamarl train --env C2-fixed --algo iatrpo --partners --seed 10  # -> runs/C2-fixed-iatrpo+partners-s10
  iamarl train --env C2-fixed --algo iatrpo --symmetric --seed 10  # -> runs/C2-fixed-iatrpo+symmetric-s10
  iamarl train --run-dir runs/R2-iatrpo-s0 --resume          # continue a stopped run
"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("train", help="train IATRPO, MATRPO or independent TRPO", description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", choices=sorted(ENVIRONMENTS), help="environment (default: from the run folder on --resume)")
    p.add_argument("--algo", choices=ALGORITHMS, help="algorithm")
    p.add_argument("--seed", type=int, help="seed (default 0)")
    p.add_argument("--config", type=Path,
                   help="TOML config file (default: trainers/configs/<env>-<algo>.toml if present)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field (repeatable)")
    p.add_argument("--traffic", metavar="LEVEL",
                   help="train in background traffic of this level (C2, C2-fixed: none, light, medium, heavy) "
                        "with trainers/configs/<env>-traffic-<algo>.toml")
    p.add_argument("--teacher", action="store_true",
                   help="with --traffic, IATRPO: imitate the scripted gap-acceptance driver before stage 2's TRPO, "
                        "with trainers/configs/<env>-traffic-teacher-iatrpo.toml (docs/traffic.md)")
    p.add_argument("--partners", action="store_true",
                   help="IATRPO's partner-robust stage 2 with trainers/configs/<env>-partners-iatrpo.toml "
                        "(its population of partners; docs/cross-play.md)")
    p.add_argument("--symmetric", action="store_true",
                   help="IATRPO: one policy for every agent, each in its own frame, with "
                        "trainers/configs/<env>-symmetric-iatrpo.toml (docs/cross-play.md)")
    p.add_argument("--run-dir", type=Path,
                   help="run folder (default: runs/<env>-<algo>-s<seed>, runs/<env>-traffic-<algo>-s<seed>, "
                        "runs/<env>-traffic-iatrpo+teacher-s<seed>, runs/<env>-iatrpo+partners-s<seed> or "
                        "runs/<env>-iatrpo+symmetric-s<seed>)")
    p.add_argument("--resume", action="store_true", help="continue the stopped run in --run-dir")
    p.add_argument("--threads", type=int, help="torch threads (overrides the config's 'threads')")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress indicator (on a terminal a bar; in a log file a line per 10 %% of the iterations)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trainers.api import partners_config_file, traffic_config_file, train, variant_config_file
    from trainers.config import parse_overrides
    from trainers.runfolder import RunError, config_path, is_run_folder, read_config

    run_dir: Path | None = args.run_dir
    try:
        overrides = parse_overrides(args.overrides)
        if args.threads is not None:
            overrides["threads"] = args.threads
        env, algo, seed = args.env, args.algo, args.seed
        if args.resume:
            if args.run_dir is None:
                raise RunError("--resume needs --run-dir")
            if not is_run_folder(args.run_dir):
                raise RunError(f"nothing to resume: {str(config_path(args.run_dir))!r} does not exist")
            stored = read_config(args.run_dir)
            pairs = (("env", env, stored.env), ("algo", algo, stored.algo), ("seed", seed, stored.seed))
            for name, given, have in pairs:
                if given is not None and given != have:
                    raise RunError(f"--{name} {given} does not match the run folder's {name} {have}")
            env, algo, seed = stored.env, stored.algo, stored.seed
        else:
            if env is None or algo is None:
                raise RunError("--env and --algo are required (or --resume with --run-dir)")
            seed = 0 if seed is None else seed
        config_file = args.config
        if args.traffic is not None:
            if args.resume:
                raise RunError("--traffic cannot change on --resume (the run folder's config has its traffic)")
            overrides.setdefault("env_config", {})["traffic"] = args.traffic
            if config_file is None:
                config_file = (variant_config_file(env, algo, "traffic-teacher") if args.teacher
                               else traffic_config_file(env, algo))
        elif args.teacher:
            raise RunError("--teacher needs --traffic LEVEL (the teacher drives in traffic)")
        if args.partners or args.symmetric:
            flags = "--symmetric --partners" if args.partners and args.symmetric else (
                "--partners" if args.partners else "--symmetric")
            if args.resume:
                raise RunError(f"{flags} cannot change on --resume (the run folder's config has its settings)")
            if args.traffic is not None:
                raise RunError(f"{flags} and --traffic are separate tuned configs; combine them with --config FILE")
            variant = "-".join(v for v, given in (("symmetric", args.symmetric), ("partners", args.partners)) if given)
            if config_file is None:
                config_file = partners_config_file(env, algo) if variant == "partners" else variant_config_file(
                    env, algo, variant)
        if args.traffic is not None:
            name = f"{env}-traffic-{algo}{'+teacher' if args.teacher else ''}-s{seed}"
        elif args.partners or args.symmetric:
            name = f"{env}-{algo}{'+symmetric' if args.symmetric else ''}{'+partners' if args.partners else ''}-s{seed}"
        else:
            name = f"{env}-{algo}-s{seed}"
        run_dir = args.run_dir if args.run_dir is not None else Path("runs") / name
        print(f"training {algo} on {env} (seed {seed}) into {run_dir}", file=sys.stderr)
        train(env, algo, seed, run_dir, overrides or None, progress=not args.no_progress, config_file=config_file,
              resume=args.resume)
    except KeyboardInterrupt:  # user errors are printed by trainers.cli.run (one line, exit code 2)
        where = run_dir if run_dir is not None else "<run folder>"
        print(f"\ninterrupted; continue with: iamarl train --run-dir {where} --resume", file=sys.stderr)
        return 130
    print(f"done: {run_dir}", file=sys.stderr)
    return 0
