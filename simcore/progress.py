"""One progress indicator for every long command: a tqdm bar on a terminal, plain lines in a log file.

tqdm redraws its bar with carriage returns, which a terminal overwrites in place but a log
file keeps: every redraw is appended to one endless line. :class:`Progress` therefore
asks its stream: on a terminal it is a tqdm bar (redrawn once per update); anywhere else
(a file, a pipe, a CI log) it writes one ordinary line whenever another
:attr:`Progress.every` of the total is done (and at the last step), with the count, the
share, the time so far, an estimate of the time left and the caller's status text.

Steps of very different sizes (a protocol's training runs and its evaluation steps) can
say how much work each is: with ``work_total``, :meth:`Progress.update` takes each step's
``work`` and the share, the bar and the estimate of the time left follow the work done
instead of the step count (the count is still shown).

It sits in :mod:`simcore` so that every layer's command can use it: ``iamarl train``
(:mod:`trainers.run`), ``iamarl evaluate`` and ``iamarl reproduce``
(:mod:`iamarl.reproduce`) and ``iamarl sumo-eval`` (:mod:`iamarl.sumo_eval_cli`).
:func:`log_to_stderr` shows :mod:`logging` messages as plain lines on stderr that do not
break a bar (``tqdm.write``).
"""

from __future__ import annotations

import logging
import sys
import time
from types import TracebackType
from typing import Any, TextIO


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    minutes, secs = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class Progress:
    """``total`` steps of ``unit``; :meth:`update` after each, :meth:`close` (or ``with``) at the end.

    ``stream`` defaults to ``sys.stderr``; ``enabled=False`` makes every call a no-op;
    ``initial`` steps were done before (a resumed run). Off a terminal a line is written
    each time the done share passes another ``every`` (0.1: at 10 %, 20 %, ...; 0: every
    update), and at the last step. ``work_total``: the steps' summed work (any unit, e.g.
    env steps); each :meth:`update` then says its ``work``, and the share and the time left
    are the work's (the step count is still shown)."""

    def __init__(self, total: int, *, desc: str = "", unit: str = "it", initial: int = 0,
                 stream: TextIO | None = None, enabled: bool = True, every: float = 0.1,
                 work_total: float | None = None) -> None:
        if total < 0 or initial < 0:
            raise ValueError(f"total and initial must be >= 0, got total={total}, initial={initial}")
        if not 0.0 <= every <= 1.0:
            raise ValueError(f"every must be in [0, 1] (a share of the total), got {every}")
        if work_total is not None and not work_total > 0:
            raise ValueError(f"work_total must be > 0 (the steps' summed work), got {work_total}")
        self.total, self.done, self.desc, self.unit, self.every = total, initial, desc, unit, every
        self.work_total, self.work_done = work_total, 0.0
        self.stream: TextIO = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.start = time.monotonic()
        self.initial = initial
        self.next_line = self._threshold_after(initial if work_total is None else 0.0)
        self.bar: Any = None
        if enabled and _is_terminal(self.stream):
            from tqdm import tqdm

            if work_total is None:
                self.bar = tqdm(total=total, initial=initial, desc=desc or None, unit=unit, file=self.stream,
                                dynamic_ncols=True)
            else:  # the bar fills with the work; the step count goes into the postfix
                self.bar = tqdm(total=work_total, desc=desc or None, file=self.stream, dynamic_ncols=True,
                                bar_format="{l_bar}{bar}| {elapsed}<{remaining}{postfix}")
                self.bar.set_postfix_str(self._count(), refresh=False)

    def _threshold_after(self, done: float) -> float:
        """The progress (steps, or work with ``work_total``) at which the next line is due: the next
        multiple of ``every`` of the total above ``done`` (``every`` 0: the next update)."""
        total = self.total if self.work_total is None else self.work_total
        if self.every == 0 or total == 0:
            return done + (1 if self.work_total is None else 1e-9)
        step = self.every * total
        return (int(done / step + 1e-9) + 1) * step

    def _count(self) -> str:
        return f"{self.done}/{self.total} {self.unit}"

    def _share(self) -> float:
        if self.work_total is not None:
            return min(1.0, self.work_done / self.work_total) if self.done < self.total else 1.0
        return self.done / self.total if self.total else 1.0

    def update(self, n: int = 1, status: str = "", work: float | None = None) -> None:
        """``n`` more steps are done; ``status`` (e.g. ``"medium"`` or ``"success=0.93"``) is shown beside the count.

        ``work``: the work of those steps (required with ``work_total``, refused without)."""
        if (work is None) != (self.work_total is None):
            raise ValueError("update's work goes with the constructor's work_total: give both or neither")
        if work is not None and work < 0:
            raise ValueError(f"work must be >= 0, got {work}")
        if not self.enabled:
            return
        self.done += n
        if work is not None:
            self.work_done += work
        if self.bar is not None:
            if self.work_total is not None:
                self.bar.set_postfix_str(f"{self._count()}; {status}" if status else self._count(), refresh=False)
                self.bar.update(work)
                return
            if status:
                self.bar.set_postfix_str(status, refresh=False)  # drawn by update: one redraw per update
            self.bar.update(n)
            return
        progress = self.done if self.work_total is None else self.work_done
        if progress + 1e-9 >= self.next_line or self.done >= self.total:
            self.stream.write(self.line(status) + "\n")
            self.stream.flush()
            self.next_line = self._threshold_after(progress)

    def line(self, status: str = "") -> str:
        """The text of one log line: ``desc: 3/10 runs (30 %), 0:12 elapsed, ~0:28 left; status``."""
        elapsed = time.monotonic() - self.start
        share = self._share()
        text = f"{self.desc}: " if self.desc else ""
        text += f"{self._count()} ({100 * share:.0f} %), {_duration(elapsed)} elapsed"
        if self.work_total is not None:
            fresh_share = share
        else:
            fresh_share = (self.done - self.initial) / self.total if self.total else 0.0
        if fresh_share > 0 and self.done < self.total:
            text += f", ~{_duration(elapsed / fresh_share * (1.0 - share))} left"
        return f"{text}; {status}" if status else text

    def write(self, message: str) -> None:
        """Print ``message`` on its own line without breaking the bar."""
        if self.bar is not None:
            self.bar.write(message, file=self.stream)
        else:
            self.stream.write(message + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if isatty is not None else False
    except (OSError, ValueError):  # a closed or detached stream
        return False


class StderrHandler(logging.Handler):
    """A :mod:`logging` handler printing plain messages to the *current* ``sys.stderr`` through
    ``tqdm.write``, so a message never breaks a :class:`Progress` bar on the same terminal."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # logging's own rule: a failing handler reports itself and carries on
            self.handleError(record)


def log_to_stderr(*names: str, level: int = logging.INFO) -> None:
    """Show the messages of loggers ``names`` (and their children) at ``level`` and above on stderr,
    one plain line each (what the ``iamarl`` command does); calling it again adds nothing."""
    for name in names:
        logger = logging.getLogger(name)
        logger.setLevel(level)
        if not any(isinstance(h, StderrHandler) for h in logger.handlers):
            logger.addHandler(StderrHandler())
