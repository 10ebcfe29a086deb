"""Evaluation in SUMO traffic and ``iamarl sumo-eval``, with small stand-in policies.

The policies follow the trainer's ``AgentPolicy.act(obs [B, D], deterministic=True)``
contract; ``trainers.policy.load_run`` is replaced by a fake run for the CLI tests, and one
end-to-end test trains a tiny run for real.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from PIL import Image

import sumo_scenarios
from evaluation.sumo.levels import evaluate_policies
from evaluation.sumo.report import write_sumo_report
from iamarl import sumo_eval_cli as sumo_cli
from iamarl.cli import main


class GoalSeeker:
    """Drives towards its goal at a cruise speed, blind to everyone else."""

    algo = "goal-seeker"

    def __init__(self, agent_name: str, speed: float = 0.6, obs_dim: int = 17) -> None:
        self.agent_name, self.speed, self.obs_dim = agent_name, speed, obs_dim
        self.calls = 0

    def act(self, obs: np.ndarray, *, deterministic: bool = True) -> np.ndarray:
        assert obs.ndim == 2 and obs.shape[1] == self.obs_dim and deterministic
        self.calls += 1
        v, w = obs[:, 2], obs[:, 3]
        heading = np.arctan2(obs[:, 5], obs[:, 4])
        desired = np.arctan2(obs[:, 9], np.maximum(obs[:, 8], 0.5) * 1.5)
        w_target = np.clip(2.0 * (desired - heading), -1.0, 1.0)
        return np.clip(np.stack([3.0 * (self.speed - v), 3.0 * (w_target - w)], axis=1), -1.0, 1.0)


class Parked:
    """Never moves (zero actions; the env's action noise jiggles it a little)."""

    algo = "parked"
    obs_dim = 17

    def __init__(self, agent_name: str) -> None:
        self.agent_name = agent_name

    def act(self, obs: np.ndarray, *, deterministic: bool = True) -> np.ndarray:
        return np.zeros((len(obs), 2))


def test_goal_seekers_succeed_without_traffic_and_suffer_with_it(cache_dir: Path) -> None:
    sf = sumo_scenarios.load_scenario("C2")  # the goal seekers arrive after 140-170 steps
    policies = [GoalSeeker("bottom"), GoalSeeker("top")]
    results = evaluate_policies(sf, policies, ["none", "heavy"], 3, seed=1, cache_dir=str(cache_dir))
    none, heavy = results
    assert [r.level for r in results] == ["none", "heavy"] and none.episodes == heavy.episodes == 3
    assert none.success > 0 and none.collision_traffic == 0.0
    assert np.isnan(none.gap_traffic_m) and np.isnan(none.traffic_speed_mps) and np.isnan(none.delay_imposed_s)
    assert none.traffic_vehicles == 0.0
    assert heavy.traffic_vehicles > 15
    assert 0 < heavy.traffic_speed_mps < 10 and 0 < heavy.baseline_speed_mps < 10
    assert np.isfinite(heavy.delay_imposed_s) and np.isfinite(heavy.gap_traffic_m)
    for r in results:
        rows = r.rows
        assert r.success == np.mean([row["success"] for row in rows])
        assert r.collision_traffic == np.mean([row["collision_traffic"] for row in rows])
        assert all(row["success"] == (row["reached_bottom"] and row["reached_top"]) for row in rows)
        collided = [row for row in rows if row["collision_agent"]]
        assert all(row["gap_agent_m"] == 0.0 for row in collided)  # a collision is a zero gap
    # the same seed meets the same episodes in every level
    assert [row["seed"] for row in none.rows] == [row["seed"] for row in heavy.rows]
    again = evaluate_policies(sf, [GoalSeeker("bottom"), GoalSeeker("top")], ["heavy"], 1, seed=1,
                              cache_dir=str(cache_dir))[0]  # fmt: skip
    assert again.rows == heavy.rows[:1]


def test_parked_cars_delay_the_traffic(cache_dir: Path) -> None:
    sf = sumo_scenarios.load_scenario("C2", {"max_steps": 120})
    result = evaluate_policies(sf, [Parked("bottom"), Parked("top")], ["medium"], 2, cache_dir=str(cache_dir))[0]
    assert result.success == 0.0 and result.collision_course == 0.0
    assert all(row["steps"] == 120 for row in result.rows)
    assert result.delay_imposed_s > 5.0
    assert result.traffic_speed_mps < result.baseline_speed_mps
    assert result.delay_imposed_s_per_vehicle_minute > 0


def test_observation_size_mismatch_is_a_clear_error(cache_dir: Path) -> None:
    sf = sumo_scenarios.load_scenario("C2")
    policies = [GoalSeeker("bottom", obs_dim=31), GoalSeeker("top", obs_dim=31)]
    with pytest.raises(ValueError, match="expects observations of size 31, the SUMO env gives 17"):
        evaluate_policies(sf, policies, ["none"], 1, cache_dir=str(cache_dir))
    with pytest.raises(ValueError, match="unknown traffic level 'rush'"):
        evaluate_policies(sf, policies, ["rush"], 1, cache_dir=str(cache_dir))


def test_report_files(tmp_path: Path, cache_dir: Path) -> None:
    sf = sumo_scenarios.load_scenario("C2", {"max_steps": 40})
    results = evaluate_policies(sf, [GoalSeeker("bottom"), GoalSeeker("top")], ["none", "light"], 2,
                                cache_dir=str(cache_dir))  # fmt: skip
    paths = write_sumo_report(results, tmp_path / "out", title="test", meta={"run": "x"})
    table = paths["markdown"].read_text()
    assert table.count("\n| none |") == 1 and table.count("\n| light |") == 1
    with paths["csv"].open() as f:
        rows = list(csv.DictReader(f))
    assert [r["level"] for r in rows] == ["none", "light"] and "delay_imposed_s" in rows[0]
    data = json.loads(paths["json"].read_text())
    assert data["run"] == "x" and len(data["levels"]) == 2 and data["levels"][0]["gap_traffic_m"] is None
    with paths["episodes"].open() as f:
        assert len(list(csv.DictReader(f))) == 4
    with Image.open(paths["figure"]) as image:
        assert image.format == "PNG" and image.size[0] > 800
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def fake_run(env_name: str = "C2-fixed", env_config: dict[str, Any] | None = None) -> SimpleNamespace:
    return SimpleNamespace(env_name=env_name, env_config=env_config or {}, algo="goal-seeker", seed=0,
                           policies=[GoalSeeker("bottom"), GoalSeeker("top")])  # fmt: skip


def test_cli_sumo_eval_with_a_fake_run(
    tmp_path: Path, cache_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = fake_run(env_config={"max_steps": 30})
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: run)
    out = tmp_path / "eval"
    code = main(["sumo-eval", str(tmp_path / "run"), "--traffic", "none,light", "--episodes", "2", "--out", str(out),
                 "--no-progress", "--cache-dir", str(cache_dir)])  # fmt: skip
    printed = capsys.readouterr().out
    assert code == 0
    assert "| none |" in printed and "| light |" in printed and "sumo_eval.png" in printed
    with (out / "sumo_eval_episodes.csv").open() as f:
        episodes = list(csv.DictReader(f))
    assert len(episodes) == 4 and all(int(e["steps"]) <= 30 for e in episodes)  # the run's env_config applied
    assert run.policies[0].calls > 0
    meta = json.loads((out / "sumo_eval.json").read_text())
    assert meta["scenario"] == "C2-fixed" and meta["episodes"] == 2


def test_cli_sumo_eval_all_levels_default_output(
    tmp_path: Path, cache_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: fake_run(env_config={"max_steps": 5}))
    run_dir = tmp_path / "run"
    code = main(["sumo-eval", str(run_dir), "--traffic", "all", "--episodes", "1", "--no-progress", "--no-baseline",
                 "--cache-dir", str(cache_dir)])  # fmt: skip
    assert code == 0
    with (run_dir / "sumo_eval" / "sumo_eval.csv").open() as f:
        assert [r["level"] for r in csv.DictReader(f)] == ["none", "light", "medium", "heavy"]
    capsys.readouterr()


def test_cli_sumo_eval_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sumo-eval", str(tmp_path / "nothing")]) == 2  # the real load_run: no such folder
    assert "does not exist" in capsys.readouterr().err
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: fake_run())
    assert main(["sumo-eval", "run", "--traffic", "rush"]) == 2
    assert "unknown level(s) ['rush']" in capsys.readouterr().err
    assert main(["sumo-eval", "run", "--episodes", "0"]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: fake_run("R3"))
    assert main(["sumo-eval", "run"]) == 2
    assert "evaluates lane-change runs" in capsys.readouterr().err
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: fake_run(env_config={"lanes": 2}))
    assert main(["sumo-eval", "run"]) == 2
    assert "road.lanes" in capsys.readouterr().err


def test_cli_sumo_net(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sumo-net", "C2", "--cache-dir", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "road.net.xml" in printed and "routes (medium)" in printed
    assert main(["sumo-net", "C9"]) == 2


def test_sumo_eval_end_to_end_with_a_trained_run(tmp_path: Path, cache_dir: Path) -> None:
    """A real (tiny) training run goes through ``trainers.policy.load_run`` into SUMO."""
    run_dir = tmp_path / "run"
    tiny = {"num_envs": 4, "rollout_steps": 8, "iterations": 2, "hidden": "[16, 16]", "vf_iters": 2,
            "vf_minibatches": 2, "checkpoint_every": 1, "tensorboard": "false"}  # fmt: skip
    sets = [arg for k, v in tiny.items() for arg in ("--set", f"{k}={v}")]
    assert main(["train", "--env", "C2-fixed", "--algo", "matrpo", "--seed", "1", "--run-dir", str(run_dir),
                 "--no-progress", *sets]) == 0  # fmt: skip
    assert main(["sumo-eval", str(run_dir), "--traffic", "light", "--episodes", "2", "--no-progress",
                 "--cache-dir", str(cache_dir)]) == 0  # fmt: skip
    with (run_dir / "sumo_eval" / "sumo_eval_episodes.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2
