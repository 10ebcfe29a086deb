"""Rollout pictures of the lane change: frames from highway-env's viewer, GIF and filmstrip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from lanechange.pictures import main, random_policy, record, scripted_policy, write_pictures


def test_scripted_episode_frames_gif_and_five_frame_filmstrip(tmp_path: Path) -> None:
    frames = record("C2-fixed", scripted_policy, seed=0, screen_width=200, screen_height=80)
    assert 100 < len(frames) <= 201  # reset frame + one per step of an episode that ends
    assert all(f.shape == (80, 200, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[-1])  # the cars moved
    gif, strip = write_pictures(frames, tmp_path, "episode")
    with Image.open(strip) as image:  # five frames under a 16 px band of step labels
        assert image.size == (5 * 200 + 4 * 6, 80 + 16)
        band = np.asarray(image.convert("RGB"))[:16]
    assert all((band[:, k * 206 : k * 206 + 200] < 100).any() for k in range(5))  # a label over every frame
    with Image.open(gif) as image:
        assert image.n_frames > 50


def test_command_line_writes_both_files(tmp_path: Path) -> None:
    args = ["--variant", "C2", "--seed", "2", "--policy", "random", "--width", "120", "--height", "64"]
    assert main([*args, "--out-dir", str(tmp_path)]) == 0
    assert (tmp_path / "lanechange_C2.gif").stat().st_size > 0
    assert (tmp_path / "lanechange_C2_filmstrip.png").stat().st_size > 0


def test_random_policy_is_seeded() -> None:
    obs = {"bottom": np.zeros(17), "top": np.zeros(17)}
    a, b = random_policy(3)(obs), random_policy(3)(obs)
    assert all(np.array_equal(a[k], b[k]) for k in obs)
