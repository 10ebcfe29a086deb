"""The shared progress indicator: a bar on a terminal, plain lines (no carriage returns) in a log file."""

from __future__ import annotations

import io
import logging

import pytest

from simcore.progress import Progress, StderrHandler, log_to_stderr


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_in_a_log_file_a_line_per_ten_percent_and_no_carriage_return() -> None:
    log = io.StringIO()
    with Progress(50, desc="sumo-eval", unit="episodes", stream=log) as bar:
        for k in range(50):
            bar.update(status=f"medium {k + 1}/50")
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 10
    assert lines[0].startswith("sumo-eval: 5/50 episodes (10 %), 0:00 elapsed, ~0:00 left; medium 5/50")
    assert lines[-1].startswith("sumo-eval: 50/50 episodes (100 %)") and "left" not in lines[-1]


def test_every_zero_writes_one_line_per_update_and_a_jump_writes_one_line() -> None:
    log = io.StringIO()
    bar = Progress(3, desc="training", unit="runs", stream=log, every=0)
    for _ in range(3):
        bar.update()
    assert [line.split(",")[0] for line in log.getvalue().splitlines()] == [
        "training: 1/3 runs (33 %)", "training: 2/3 runs (67 %)", "training: 3/3 runs (100 %)"]
    log = io.StringIO()
    bar = Progress(10, stream=log)
    bar.update(7)  # one step over several thresholds: one line
    bar.update(3)
    assert [line.split(" (")[0] for line in log.getvalue().splitlines()] == ["7/10 it", "10/10 it"]


def test_a_resumed_count_starts_at_initial() -> None:
    log = io.StringIO()
    bar = Progress(100, initial=45, stream=log)
    for _ in range(4):
        bar.update()
    assert log.getvalue() == ""  # 46..49 of 100: no new 10 % mark after 45
    bar.update()
    assert log.getvalue().startswith("50/100 it (50 %)")


def test_on_a_terminal_it_is_one_tqdm_bar_redrawn_once_per_update() -> None:
    screen = Terminal()
    bar = Progress(4, desc="evaluating", unit="steps", stream=screen)
    assert bar.bar is not None
    bar.bar.miniters, bar.bar.mininterval = 0, 0.0
    before = screen.getvalue().count("\r")
    bar.update(status="R2/iatrpo seed 0")
    assert screen.getvalue().count("\r") - before == 1  # set_postfix_str does not redraw on its own
    assert "R2/iatrpo seed 0" in screen.getvalue()
    bar.close()


def test_with_work_the_share_and_the_time_left_follow_the_work_not_the_step_count() -> None:
    log = io.StringIO()
    bar = Progress(4, desc="protocol", unit="steps", stream=log, every=0, work_total=100.0)
    bar.update(status="long run", work=70.0)  # 1 of 4 steps, but 70 % of the work
    bar.update(status="short run", work=10.0)
    bar.update(2, status="evaluated", work=20.0)
    lines = log.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == ["protocol: 1/4 steps (70 %)", "protocol: 2/4 steps (80 %)",
                                                       "protocol: 4/4 steps (100 %)"]
    assert lines[0].endswith("; long run") and "left" in lines[0] and "left" not in lines[-1]
    log = io.StringIO()
    bar = Progress(10, stream=log, work_total=10.0)  # a line per 10 % of the work, however many steps
    for _ in range(9):
        bar.update(work=0.5)
    assert [line.split(" (")[0] for line in log.getvalue().splitlines()] == ["2/10 it", "4/10 it", "6/10 it",
                                                                            "8/10 it"]
    with pytest.raises(ValueError, match="work goes with the constructor's work_total"):
        bar.update()
    with pytest.raises(ValueError, match="work goes with the constructor's work_total"):
        Progress(3, stream=log).update(work=1.0)
    with pytest.raises(ValueError, match="work must be >= 0"):
        bar.update(work=-1.0)
    with pytest.raises(ValueError, match="work_total must be > 0"):
        Progress(3, work_total=0.0)


def test_with_work_on_a_terminal_the_bar_fills_with_the_work_and_shows_the_count() -> None:
    screen = Terminal()
    bar = Progress(4, desc="protocol", unit="steps", stream=screen, work_total=100.0)
    bar.bar.miniters, bar.bar.mininterval = 0, 0.0
    bar.update(status="C2/iatrpo seed 0", work=50.0)
    assert bar.bar.n == 50.0
    assert "50%" in screen.getvalue() and "1/4 steps; C2/iatrpo seed 0" in screen.getvalue()
    bar.close()


def test_disabled_writes_nothing_and_bad_arguments_are_named() -> None:
    log = io.StringIO()
    bar = Progress(5, stream=log, enabled=False)
    bar.update(5)
    bar.close()
    assert log.getvalue() == ""
    with pytest.raises(ValueError, match="total and initial"):
        Progress(-1)
    with pytest.raises(ValueError, match=r"every must be in \[0, 1\]"):
        Progress(5, every=2.0)


def test_log_to_stderr_prints_plain_messages_once(capsys: pytest.CaptureFixture[str]) -> None:
    name = "iamarl-test-progress-logger"
    log_to_stderr(name)
    log_to_stderr(name)  # a second call adds no second handler
    logger = logging.getLogger(name)
    assert sum(isinstance(h, StderrHandler) for h in logger.handlers) == 1
    logger.info("evaluated R2/iatrpo seed 0")
    assert capsys.readouterr().err == "evaluated R2/iatrpo seed 0\n"
    for handler in list(logger.handlers):
        logger.removeHandler(handler)
