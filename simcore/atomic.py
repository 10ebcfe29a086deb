"""Atomic file writes: every file a user trusts (checkpoints, results, pictures) is written
beside its target under a temporary name, flushed to disk and moved into place with
``os.replace``, so a crash never leaves a half-written file under the real name.

One mechanism for the whole project: :func:`atomic_write` takes a callback that fills the
temporary path (Pillow, matplotlib, ``torch.save`` ...); :func:`atomic_write_bytes` and
:func:`atomic_write_text` cover the common cases. Files get mode 0644 (``mkstemp`` alone
would leave them 0600).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

FILE_MODE = 0o644


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then move it onto ``path``.

    The temporary name keeps ``path``'s suffix, so writers that infer the format from the
    file name (Pillow, matplotlib) still work. Returns ``path`` as a :class:`Path`.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}")
    os.close(handle)
    tmp = Path(name)
    try:
        write(tmp)
        with tmp.open("rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    return atomic_write(path, write)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically."""

    def write(tmp: Path) -> None:
        with tmp.open("w", encoding="utf-8", newline="") as f:
            f.write(text)

    return atomic_write(path, write)
