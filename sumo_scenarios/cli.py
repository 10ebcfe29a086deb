"""``iamarl sumo-net``: generate a scenario's SUMO network and routes (the host's own command).

``iamarl sumo-net SCENARIO`` generates (or, with ``--force``, regenerates) the scenario's
SUMO network and routes in the cache and prints where they are. ``--train-config OUT.toml``
also writes a training config whose ``[env]`` is the scenario's lane change (``name``: its
variant, ``config``: every lane-change field of the file, the cars included), so ``iamarl
train --env VARIANT --config OUT.toml`` trains on the road and cars of the file and ``iamarl sumo-eval RUN
--scenario FILE`` finds nothing that differs (``docs/scenarios.md``). Evaluating trained
policies in SUMO traffic (``iamarl sumo-eval``) is the application layer's
(:mod:`iamarl.sumo_eval_cli`): this package imports neither the trainer nor the evaluation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    n = subparsers.add_parser(
        "sumo-net", help="generate a scenario's SUMO network and routes",
        description="Generate the SUMO network (netconvert) and the routes of every traffic level of a lane-change "
        "scenario into the cache, and print where they are and how to open them in sumo-gui. A scenario already "
        "in the cache (same network and route settings) is reused unless --force is given.",
    )
    n.add_argument("scenario", help="scenario name (C2, C2-fixed, C3, C4, merge) or .toml file")
    n.add_argument("--force", action="store_true", help="regenerate even if cached")
    n.add_argument("--train-config", metavar="OUT.toml", default=None,
                   help="also write a training config for `iamarl train --config OUT.toml`: [env] name and config "
                        "are the scenario's lane change (its variant and every lane-change field of the file)")
    n.add_argument("--cache-dir", default=None,
                   help="folder of the generated networks and routes (default: $IAMARL_SUMO_CACHE, else "
                        "$XDG_CACHE_HOME/iamarl/sumo, else ~/.cache/iamarl/sumo)")
    n.set_defaults(func=sumo_net_main)


def fail(message: str) -> int:
    """Print ``iamarl: error: message`` to stderr; returns the exit code 2."""
    print(f"iamarl: error: {message}", file=sys.stderr)
    return 2


def sumo_net_main(args: argparse.Namespace) -> int:
    from sumo_scenarios.backend import SumoError
    from sumo_scenarios.network import ensure_network
    from sumo_scenarios.scenario_file import ScenarioFileError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
        files = ensure_network(scenario, args.cache_dir, force=args.force)
    except (ScenarioFileError, SumoError, ValueError, FileNotFoundError) as error:
        return fail(str(error))
    print(f"directory: {files.directory}")
    print(f"  network: {files.net}")
    for level, path in files.routes.items():
        print(f"  routes ({level}): {path}")
    print(f"open with: sumo-gui -n {files.net} -r {files.routes_for(next(iter(files.routes)))}")
    if args.train_config is not None:
        print(f"training config: {write_train_config(scenario, args.train_config)}")
    return 0


def train_config(scenario: Any) -> dict[str, Any]:
    """The ``[env]`` table of a training config for ``scenario`` (a :class:`ScenarioFile`)."""
    return {"env": {"name": scenario.variant, "config": scenario.lanechange_overrides()}}


def write_train_config(scenario: Any, path: str | Path) -> Path:
    """Write :func:`train_config` as TOML (atomically), with a comment naming the scenario file."""
    import tomli_w

    from simcore.atomic import atomic_write_text

    header = (f"# training config of scenario {scenario.name!r} ({scenario.source}), written by iamarl sumo-net\n"
              f"# iamarl train --env {scenario.variant} --config {path} --algo ALGO\n"
              f"# then: iamarl sumo-eval RUN --scenario {scenario.source}\n")
    return atomic_write_text(path, header + tomli_w.dumps(train_config(scenario)))
