"""Shared fixtures of the SUMO tests: one network cache per session, process helpers."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session-wide network cache (networks are generated once, not in ~/.cache)."""
    return tmp_path_factory.mktemp("sumo-cache")


@pytest.fixture
def sumo_children() -> Callable[[], list[int]]:
    """The function listing this process's live SUMO children (see :func:`child_sumo_processes`)."""
    return child_sumo_processes


def child_sumo_processes() -> list[int]:
    """PIDs of live (non-zombie) SUMO processes whose parent is this test process."""
    me = os.getpid()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # pid (comm) state ppid ...
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        state, ppid = stat[stat.rindex(")") + 2 :].split()[:2]
        if int(ppid) == me and comm.startswith("sumo") and state != "Z":
            found.append(int(entry.name))
    return found
