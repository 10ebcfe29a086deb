"""Fault injection on real training processes: SIGKILL at random moments (half of them at random points of the
run's progress, so they differ however loaded the machine is), kills inside a checkpoint
write, two writers at once. After every fault the resumed run must end bit-identical to an
uninterrupted one (``metrics.csv`` apart from its timing columns, and the final model's bytes),
with every iteration in ``metrics.csv`` exactly once.

The processes are forked from one server (:mod:`tests.trainers.fork_trainer`), so a kill costs
no start-up time; each test takes a few seconds.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.trainers.fork_trainer import ForkTrainer
from trainers.runfolder import TIMING_COLUMNS, final_model_path, is_done

# IATRPO: two phases (stage 1 in stage1/, then stage 2), so kills land in both and between them;
# a checkpoint every iteration, so kills land inside checkpoint writes too; the critic thread on.
RUN: dict[str, Any] = {
    "env": "R2",
    "algo": "iatrpo",
    "seed": 3,
    "overrides": {"stage1_iterations": 5, "stage2_iterations": 5, "num_envs": 8, "rollout_steps": 16,
                  "checkpoint_every": 1, "critic_thread": True, "tensorboard": False,
                  "hidden": [16, 16], "cg_iters": 4, "vf_iters": 2, "vf_minibatches": 2},
}
ITERATIONS = 10
KILLS = 12


def metrics_without_timing(run_dir: Path) -> list[list[str]]:
    lines = [line.split(",") for line in (run_dir / "metrics.csv").read_text().splitlines()]
    keep = [i for i, name in enumerate(lines[0]) if name not in TIMING_COLUMNS]
    return [[row[i] for i in keep] for row in lines]


def wait_for_rows(run_dir: Path, rows: int, deadline: float) -> None:
    """Until ``metrics.csv`` has ``rows`` lines (header included), the run is done, or ``deadline`` seconds pass."""
    end = time.monotonic() + deadline
    path = run_dir / "metrics.csv"
    while time.monotonic() < end and not is_done(run_dir):
        try:
            if len(path.read_text().splitlines()) >= rows:
                return
        except OSError:  # not written yet
            pass
        time.sleep(0.005)


def iterations_in_metrics(run_dir: Path) -> list[int]:
    return [int(row[0]) for row in metrics_without_timing(run_dir)[1:]]


@pytest.fixture(scope="module")
def trainer(tmp_path_factory: pytest.TempPathFactory) -> Any:
    with ForkTrainer(tmp_path_factory.mktemp("server") / "stderr.txt") as server:
        yield server


@pytest.fixture(scope="module")
def whole(trainer: ForkTrainer, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    """The uninterrupted run every faulty one is compared with, and the span to draw kill moments from:
    its training time (``wall_time`` of the last row) plus a third for the start-up and the final files."""
    run_dir = tmp_path_factory.mktemp("whole") / "run"
    pid = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"])
    assert trainer.wait(pid) == 0
    header, *rows = (run_dir / "metrics.csv").read_text().splitlines()
    training = float(rows[-1].split(",")[header.split(",").index("wall_time")])
    return run_dir, 1.33 * training


def assert_same_run(run_dir: Path, whole: Path) -> None:
    assert is_done(run_dir)
    assert iterations_in_metrics(run_dir) == list(range(1, ITERATIONS + 1))  # none lost, none twice
    assert metrics_without_timing(run_dir) == metrics_without_timing(whole)
    assert final_model_path(run_dir).read_bytes() == final_model_path(whole).read_bytes()
    assert not list(run_dir.rglob(".*.tmp*"))


def test_sigkill_at_random_moments_then_resume_is_bit_identical(
    trainer: ForkTrainer, whole: tuple[Path, float], tmp_path: Path
) -> None:
    reference, span = whole
    rng = np.random.default_rng(2026)
    kills = runs = 0
    rows_at_kill: set[int] = set()  # how far the runs had got when killed: the kills' moments differ
    while kills < KILLS:  # a run that ends before its next kill is checked, and a fresh one started
        run_dir = tmp_path / f"killed-{runs}"
        runs += 1
        while not is_done(run_dir):  # bounded: once KILLS kills are done, the next start runs to the end
            pid = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"])
            if kills < KILLS:
                if kills % 2:  # every other kill at a moment of the run's progress, whatever the machine's load
                    wait_for_rows(run_dir, int(rng.integers(2, ITERATIONS + 1)), deadline=3.0 * span)
                    time.sleep(float(rng.uniform(0.0, 0.05)))
                else:  # the others at a random time: the start-up, between the stages, the final files too
                    time.sleep(float(rng.uniform(0.0, span)))
                trainer.kill(pid)
            code = trainer.wait(pid)
            assert code in (0, -9)
            kills += code == -9
            if code == -9 and (run_dir / "metrics.csv").is_file():
                rows_at_kill.add(len((run_dir / "metrics.csv").read_text().splitlines()))
        assert_same_run(run_dir, reference)
    assert len(rows_at_kill) >= 3, rows_at_kill


@pytest.mark.parametrize("kill_at", ["rotation", "rename"])
@pytest.mark.parametrize("kill_on", [1, 4, 6])
def test_a_kill_inside_a_checkpoint_write_resumes_exactly(
    trainer: ForkTrainer, whole: tuple[Path, float], tmp_path: Path, kill_at: str, kill_on: int
) -> None:
    run_dir = tmp_path / "killed"
    pid = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"], kill_at=kill_at,
                        kill_on=kill_on)
    assert trainer.wait(pid) == -9  # it killed itself in the middle of writing a checkpoint
    assert not is_done(run_dir)
    if kill_at == "rename":
        assert list(run_dir.rglob(".latest.pt.*.tmp.pt"))  # the complete new checkpoint, never moved in
    pid = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"])
    assert trainer.wait(pid) == 0
    assert_same_run(run_dir, whole[0])


def test_two_writers_at_once_one_trains_the_other_is_refused(
    trainer: ForkTrainer, whole: tuple[Path, float], tmp_path: Path
) -> None:
    run_dir = tmp_path / "shared"
    first = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"])
    second = trainer.start(RUN["env"], RUN["algo"], RUN["seed"], run_dir, RUN["overrides"])
    codes = sorted([trainer.wait(first), trainer.wait(second)])
    # 3: RunLockedError. 0 twice happens only if the second started after the first had finished,
    # which a forked start milliseconds later cannot do with a run of this length.
    assert codes == [0, 3]
    assert_same_run(run_dir, whole[0])
