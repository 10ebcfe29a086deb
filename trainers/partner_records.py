"""What a partner-robust run's folder records of its partners (``partners.json``): torch-free.

Each partner of ``stage2_partners`` is recorded with its folder (as the config gives it), env,
algorithm, seed and the SHA-256 of its ``final/model.pt`` (:class:`PartnerRecord`). A resumed
run compares the partners it loads with the record (:func:`check_recorded`); the cross-play
evaluation reads the record to tell held-out teams from teams that trained together
(:func:`evaluation.cross_play.trained_together`), which is why this lives apart from
:mod:`trainers.partners` (the frozen models and their actions, which need torch).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from simcore.atomic import atomic_write_text
from trainers.runfolder import RunError

PARTNERS_FILE = "partners.json"


@dataclass(frozen=True)
class PartnerRecord:
    """One partner as the run folder records it."""

    path: str  # as given in the config
    env: str
    algo: str
    seed: int
    model_sha256: str


def model_sha256(path: Path) -> str:
    """SHA-256 of a model file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_records(run_dir: Path, records: Sequence[PartnerRecord]) -> Path:
    """Write ``partners.json`` (atomically)."""
    text = json.dumps({"partners": [asdict(r) for r in records]}, indent=2) + "\n"
    return atomic_write_text(Path(run_dir) / PARTNERS_FILE, text)


def recorded_partners(run_dir: str | Path) -> list[PartnerRecord]:
    """The partners a run folder's ``partners.json`` records; empty for a run trained without partners."""
    path = Path(run_dir) / PARTNERS_FILE
    if not path.is_file():
        return []
    return [PartnerRecord(**r) for r in json.loads(path.read_text(encoding="utf-8"))["partners"]]


def check_recorded(run_dir: Path, records: Sequence[PartnerRecord]) -> None:
    """On resume: the partners loaded now must be the recorded ones (same folders, same model bytes);
    a :class:`RunError` naming the partner otherwise. Writes the file if it is missing."""
    path = Path(run_dir) / PARTNERS_FILE
    if not path.is_file():
        write_records(run_dir, records)
        return
    stored = recorded_partners(run_dir)
    if [r.path for r in stored] != [r.path for r in records]:
        raise RunError(f"{path} records the partners {[r.path for r in stored]}, the config now names "
                       f"{[r.path for r in records]}; a resumed run keeps its partners")
    for old, new in zip(stored, records, strict=True):
        if old != new:
            raise RunError(f"partner {new.path!r} changed since this run started (its final/model.pt has "
                           f"SHA-256 {new.model_sha256[:12]}..., {path} recorded {old.model_sha256[:12]}...; "
                           f"or its env/algo/seed differ): resuming would not be the same run")
