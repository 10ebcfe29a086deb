"""A training process that can be killed at any moment, cheaply: the fork server of the fault-injection tests.

Starting ``python -m iamarl train`` costs seconds of imports (torch), which would make a
test with many kills slow. :class:`ForkTrainer` starts one server process that imports the
trainer once and never runs torch itself; for every :meth:`ForkTrainer.start` it forks a
child that calls :func:`trainers.api.train` into a run folder and exits. The child is a real
process: the test SIGKILLs it whenever it likes, exactly as a user's ``kill -9`` or the
kernel's OOM killer would. Forking before torch has started any thread keeps the child's
torch thread pools sound.

A child can also be asked to kill itself at a chosen point of a checkpoint write
(``kill_at``): ``"rotation"`` (just after ``latest.pt`` became ``previous.pt``, before the
new one is written) or ``"rename"`` (the new checkpoint complete in its temporary file, not
yet moved onto ``latest.pt``), at the ``kill_on``-th checkpoint write of that child.

Exit codes of a child: 0 trained (or found the run finished), 3 the run folder was locked by
another writer (``RunLockedError``), 4 another error (its message on the child's stderr).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

SERVER = r'''
import json, os, signal, sys
from pathlib import Path
import trainers.api as api
import torch._dynamo  # noqa: F401  (imported lazily by the optimisers; once here, not in every child)
import robotnav, lanechange  # noqa: F401,E401
import trainers.curves, matplotlib.pyplot  # noqa: F401,E401  (the run folder's curves.png)
from trainers.runlock import RunLockedError

def arm(kill_at, kill_on):
    real_replace = os.replace
    count = [0]
    def replace(src, dst, *args, **kwargs):
        name = Path(dst).name
        if kill_at == "rotation" and name == "previous.pt":
            real_replace(src, dst, *args, **kwargs)
            count[0] += 1
            if count[0] == kill_on:
                os.kill(os.getpid(), signal.SIGKILL)
            return None
        if kill_at == "rename" and name == "latest.pt":
            count[0] += 1
            if count[0] == kill_on:
                os.kill(os.getpid(), signal.SIGKILL)
        return real_replace(src, dst, *args, **kwargs)
    os.replace = replace

def child(job):
    code = 0
    try:
        if job.get("kill_at"):
            arm(job["kill_at"], job["kill_on"])
        api.train(job["env"], job["algo"], job["seed"], job["run_dir"], job["overrides"], progress=False)
    except RunLockedError as error:
        print(error, file=sys.stderr)
        code = 3
    except Exception as error:
        print(f"{type(error).__name__}: {error}", file=sys.stderr)
        code = 4
    sys.stderr.flush()
    os._exit(code)

print("ready", flush=True)
for line in sys.stdin:
    command = json.loads(line)
    if command["op"] == "start":
        pid = os.fork()
        if pid == 0:
            child(command["job"])
        print(pid, flush=True)
    else:  # wait: reap the child, report its exit code or -signal
        _, status = os.waitpid(command["pid"], 0)
        print(os.waitstatus_to_exitcode(status), flush=True)
'''


class ForkTrainer:
    """One server process; :meth:`start` forks a training child and returns its pid."""

    def __init__(self, stderr_file: Path) -> None:
        self._stderr = stderr_file.open("w")
        self._server = subprocess.Popen(
            [sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
            text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
        assert self._server.stdout is not None
        ready = self._server.stdout.readline().strip()
        if ready != "ready":
            raise RuntimeError(f"the fork server did not start (said {ready!r}); see {stderr_file}")

    def _ask(self, command: dict[str, Any]) -> int:
        assert self._server.stdin is not None and self._server.stdout is not None
        self._server.stdin.write(json.dumps(command) + "\n")
        self._server.stdin.flush()
        return int(self._server.stdout.readline())

    def start(self, env: str, algo: str, seed: int, run_dir: Path, overrides: dict[str, Any],
              kill_at: str | None = None, kill_on: int = 1) -> int:
        """Fork a child that trains into ``run_dir``; returns its pid at once."""
        job = {"env": env, "algo": algo, "seed": seed, "run_dir": str(run_dir), "overrides": overrides,
               "kill_at": kill_at, "kill_on": kill_on}
        return self._ask({"op": "start", "job": job})

    def wait(self, pid: int) -> int:
        """Wait for a child; its exit code, or minus the signal that ended it (-9 for SIGKILL)."""
        return self._ask({"op": "wait", "pid": pid})

    @staticmethod
    def kill(pid: int) -> None:
        """SIGKILL a child (it stays a zombie until :meth:`wait`, so the pid cannot be reused)."""
        os.kill(pid, signal.SIGKILL)

    def close(self) -> None:
        if self._server.stdin is not None:
            self._server.stdin.close()
        self._server.wait(timeout=30)
        self._stderr.close()

    def __enter__(self) -> ForkTrainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
