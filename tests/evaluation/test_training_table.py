"""reproduce.training_table: one row per finished run, with the run's total training wall time."""

from __future__ import annotations

from pathlib import Path

from evaluation.files import read_csv_columns
from iamarl.reproduce import TrainJob, training_table
from trainers.runfolder import DONE_FILE


def _run(tmp_path: Path, name: str, done: bool) -> Path:
    run = tmp_path / name
    run.mkdir()
    # wall_time accumulates over the whole run, across the IATRPO stages
    (run / "metrics.csv").write_text(
        "iteration,stage,success_rate,wall_time\n1,1,0.1,2.0\n2,1,0.2,4.0\n3,2,0.5,7.0\n4,2,0.9,10.5\n"
    )
    if done:
        (run / DONE_FILE).write_text("done\n")
    return run


def test_training_table_takes_the_final_cumulative_wall_time(tmp_path: Path) -> None:
    jobs = [
        TrainJob("R2", "iatrpo", 0, _run(tmp_path, "a", done=True), {}),
        TrainJob("R2", "iatrpo", 1, _run(tmp_path, "b", done=False), {}),
    ]
    path, rows = training_table(jobs, tmp_path)
    assert rows == [["R2", "iatrpo", 0, 4, 10.5, 0.9]]
    assert read_csv_columns(path)["train_wall_time_s"] == ["10.5"]
