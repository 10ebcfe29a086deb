"""``iamarl reproduce --backend {local,ray} [--address HOST:PORT]``: the flags and their check.

Kept out of :mod:`iamarl.evaluate_cli` so that the reproduce parser gains two lines only.
"""

from __future__ import annotations

import argparse
from typing import Any

from iamarl.reproduce import BACKENDS


def add_backend_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="local: worker processes on this machine (default); ray: every training run and "
                             "evaluation group a Ray task (needs the ray extra)")
    parser.add_argument("--address", default=None, metavar="HOST:PORT",
                        help="with --backend ray: the Ray cluster's head (`ray start --head` prints it; default: "
                             "a local Ray instance). Run folders must be on a file system every node mounts")


def backend_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``backend`` and ``address`` for :func:`iamarl.reproduce.reproduce`; a ``ValueError`` for
    ``--address`` without ``--backend ray``."""
    if args.address is not None and args.backend != "ray":
        raise ValueError("--address needs --backend ray")
    return {"backend": args.backend, "address": args.address}
