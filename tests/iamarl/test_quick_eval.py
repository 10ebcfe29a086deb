"""The quick success-rate check: seeded (mean and sampled actions), one summary per episode."""

from __future__ import annotations

from pathlib import Path

from iamarl.quick_eval import quick_success
from trainers.api import train

TINY = {"num_envs": 4, "rollout_steps": 8, "iterations": 1, "hidden": [16, 16], "vf_iters": 1}


def test_quick_success_is_seeded_and_counts_each_episode_once(tmp_path: Path) -> None:
    run = train("R2", "independent", 0, tmp_path / "r", TINY, progress=False)
    a = quick_success(run, 30, seed=5)
    assert a == quick_success(run, 30, seed=5)
    assert set(a) == {"success_rate", "mean_length", "reach_left", "reach_right"}
    assert 0.0 <= a["success_rate"] <= min(a["reach_left"], a["reach_right"]) <= 1.0
    # lengths are the episodes' own (a finished env keeps reporting done while others run)
    assert 1.0 <= a["mean_length"] <= 150.0
    b = quick_success(run, 30, seed=5, deterministic=False)
    assert 0.0 <= b["success_rate"] <= 1.0
    assert b == quick_success(run, 30, seed=5, deterministic=False)  # sampled actions are seeded too
    assert b["mean_length"] != a["mean_length"]  # and really sampled
