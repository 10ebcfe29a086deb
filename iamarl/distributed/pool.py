"""The Ray backend of ``iamarl reproduce``: a pool with ``imap_unordered`` whose items are Ray tasks.

:mod:`iamarl.reproduce` drives its training runs and evaluation groups through a pool's
``imap_unordered(fn, items)`` (a ``multiprocessing`` pool by default). :class:`RayPool`
offers the same method, so the protocol's code is the same on both backends: each item
becomes one Ray task (``ray.remote(fn).options(num_cpus=..., max_retries=...)``), results
come back as they finish (``ray.wait``). A task's CPU count is :func:`cpus_of` its item: a
training run asks for ``threads`` CPUs, twice that with the critic thread; an evaluation
group asks for its torch threads.

Retries: a task whose worker process or node dies is re-run by Ray up to
:data:`MAX_RETRIES` times, and a training run then resumes from its own checkpoint (the run
folder's resume, :func:`trainers.api.train`). Exceptions inside a task are not retried
(``_train_one`` returns them as the run's failure, as with the local pool): they are
deterministic, a retry would fail again.

Run folders are written where the command says, by whichever node runs the task: on a
cluster of several machines ``--out`` must be on a file system that every node mounts
at the same path.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from types import TracebackType
from typing import Any

from iamarl.distributed.address import connect

MAX_RETRIES = 3
"""How often Ray re-runs a task whose worker or node died."""


def cpus_of(item: Any) -> float:
    """The CPUs one task of ``item`` takes: a ``TrainJob`` ``threads x (2 with the critic thread, else 1)``;
    an evaluation group ``(k, dirs, kwargs)`` its ``threads``; anything else 1."""
    overrides = getattr(item, "overrides", None)
    if isinstance(overrides, dict):
        threads = int(overrides.get("threads", 1))
        return float(threads * (2 if overrides.get("critic_thread", False) else 1))
    if isinstance(item, tuple) and len(item) == 3 and isinstance(item[2], dict):
        return float(item[2].get("threads", 1))
    return 1.0


def lost_result(item: Any, error: BaseException, retries: int) -> Any:
    """What a task lost after ``retries`` retries returns: a training run's ``(job, 0.0, error text)``
    (``_train_one``'s failure shape: the protocol reports it and carries on); anything else re-raises."""
    if hasattr(item, "run_dir"):
        return item, 0.0, f"the Ray task was lost after {retries} retries: {type(error).__name__}: {error}"
    raise error


class RayPool:
    """``imap_unordered`` over Ray tasks on the cluster at ``address`` (None: a local Ray instance).

    ``close``/``join`` and ``with`` work as on a ``multiprocessing`` pool; they leave the Ray
    connection open (it ends with the process)."""

    def __init__(self, address: str | None = None, *, max_retries: int = MAX_RETRIES,
                 cpus: Callable[[Any], float] = cpus_of, **init_kwargs: Any) -> None:
        if not isinstance(max_retries, int) or max_retries < 0:
            raise ValueError(f"max_retries must be an integer >= 0, got {max_retries!r}")
        self.ray = connect(address, **init_kwargs)
        self.address = address
        self.max_retries = max_retries
        self.cpus = cpus
        self._remotes: dict[Callable[..., Any], Any] = {}

    def total_cpus(self) -> int:
        """The cluster's CPUs now (what Ray reports)."""
        return int(self.ray.cluster_resources().get("CPU", 0))

    def _remote(self, fn: Callable[..., Any]) -> Any:
        if fn not in self._remotes:
            self._remotes[fn] = self.ray.remote(fn)
        return self._remotes[fn]

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """``fn(item)`` for every item as a Ray task; yields the results in the order they finish."""
        remote = self._remote(fn)
        items_of = {remote.options(num_cpus=self.cpus(item), max_retries=self.max_retries,
                                   retry_exceptions=False).remote(item): item for item in items}
        pending = list(items_of)
        while pending:
            ready, pending = self.ray.wait(pending, num_returns=1)
            try:
                yield self.ray.get(ready[0])
            except self.ray.exceptions.RayError as error:  # the task's worker or node died once too often
                yield lost_result(items_of[ready[0]], error, self.max_retries)

    def close(self) -> None:
        """Nothing to close: tasks end on their own (kept for the ``multiprocessing`` pool's interface)."""

    def join(self) -> None:
        """See :meth:`close`."""

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
