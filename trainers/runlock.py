"""One writer per run folder: an OS file lock on ``run_dir/.lock`` that names its holder.

:func:`run_lock` holds an exclusive ``fcntl.flock`` on ``run_dir/.lock`` for as long as a
training call writes the folder. A second writer (another ``iamarl train``, a ``--resume``,
a ``reproduce`` worker) fails at once with :class:`RunLockedError`, naming the holder's pid
and host, before it reads or writes anything else in the folder. The OS drops the lock when
its holder exits, however it exits (SIGKILL included), so a lock is never stale in the OS's
eyes; what a dead holder leaves is its note in the file, and the next writer says that it
takes over ("the previous holder ... did not finish"). The note is cleared on a clean
release. Written by hand because ``fcntl.flock`` is the whole mechanism (the ``filelock``
package adds nothing here but a dependency); on systems without ``fcntl`` (Windows) the
lock degrades to the note alone, with a warning.

Locks are per host: ``flock`` on a network file system (NFS) is only as good as that file
system's lock support.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from trainers.runfolder import RunError

LOCK_FILE = ".lock"


class RunLockedError(RunError):
    """Another process is writing this run folder."""


def holder_note() -> str:
    return f"pid {os.getpid()} on host {socket.gethostname()}"


@contextmanager
def run_lock(run_dir: str | Path) -> Iterator[None]:
    """Hold ``run_dir``'s lock while the body runs (creates ``run_dir`` if needed)."""
    root = Path(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - no flock on this platform
            fcntl = None  # type: ignore[assignment]
            print(f"warning: no fcntl on this platform; {path} is a note, not a lock", file=sys.stderr)
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 256, 0).decode(errors="replace").strip() or "another process"
                raise RunLockedError(
                    f"run folder {str(root)!r} is being written by {holder} (lock {str(path)!r}); "
                    "wait for it to finish or stop it, then run again"
                ) from None
        previous = os.pread(fd, 256, 0).decode(errors="replace").strip()
        if previous:
            print(f"taking over {str(root)!r}: the previous writer ({previous}) did not finish", file=sys.stderr)
        os.ftruncate(fd, 0)
        os.pwrite(fd, (holder_note() + "\n").encode(), 0)
        os.fsync(fd)
        completed = False
        try:
            yield
            completed = True
        finally:
            if completed:
                os.ftruncate(fd, 0)  # a clean release leaves no note
    finally:
        os.close(fd)  # closing the descriptor releases the flock
