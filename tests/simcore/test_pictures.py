"""GIFs, filmstrips and episode recording, on synthetic frames and a tiny parallel env."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from simcore.pictures import filmstrip, filmstrip_indices, record_episode, save_filmstrip, save_gif

PALETTE = np.array([[255, 0, 0], [0, 128, 255], [20, 200, 60], [250, 250, 250], [0, 0, 0], [128, 64, 0]], np.uint8)


def frames(count: int, height: int = 12, width: int = 16) -> list[np.ndarray]:
    return [np.broadcast_to(PALETTE[i % len(PALETTE)], (height, width, 3)).copy() for i in range(count)]


def test_gif_round_trip(tmp_path: Path) -> None:
    path = save_gif(frames(6), tmp_path / "sub" / "episode.gif", fps=20)
    with Image.open(path) as gif:
        assert gif.n_frames == 6 and gif.size == (16, 12)
        assert gif.info["duration"] == 50 and gif.info["loop"] == 0
        for i in range(6):
            gif.seek(i)
            np.testing.assert_array_equal(np.asarray(gif.convert("RGB"))[0, 0], PALETTE[i])
    assert [p.name for p in path.parent.iterdir()] == ["episode.gif"]  # no temp file left behind


def test_filmstrip_picks_first_last_and_evenly_spaced(tmp_path: Path) -> None:
    np.testing.assert_array_equal(filmstrip_indices(41, 5), [0, 10, 20, 30, 40])
    np.testing.assert_array_equal(filmstrip_indices(3, 5), [0, 1, 2])
    strip = filmstrip(frames(6), count=3, gap=2)
    assert strip.shape == (12, 3 * 16 + 2 * 2, 3)
    # frames 0, 2 (round(2.5) -> 2) and 5 with white gaps between them
    np.testing.assert_array_equal(strip[0, 0], PALETTE[0])
    np.testing.assert_array_equal(strip[0, 16], [255, 255, 255])
    np.testing.assert_array_equal(strip[0, 18], PALETTE[2])
    np.testing.assert_array_equal(strip[0, -1], PALETTE[5])
    path = save_filmstrip(frames(10), tmp_path / "strip.png")
    with Image.open(path) as png:
        assert png.size == (5 * 16 + 4 * 6, 12)
    # saving again replaces the file
    save_filmstrip(frames(2), path)
    with Image.open(path) as png:
        assert png.size == (2 * 16 + 6, 12)


def test_bad_frames_are_rejected_with_a_reason(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="frames is empty"):
        save_gif([], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="frame 1 has shape"):
        save_gif([frames(1)[0], frames(1, height=5)[0]], tmp_path / "a.gif")
    with pytest.raises(ValueError, match=r"frame 0 must be an \[H, W, 3\] uint8 array"):
        save_filmstrip([np.zeros((4, 4, 3))], tmp_path / "a.png")
    with pytest.raises(ValueError, match="fps must be > 0"):
        save_gif(frames(2), tmp_path / "a.gif", fps=0)
    with pytest.raises(ValueError, match="count must be >= 1"):
        filmstrip(frames(2), count=0)
    assert not any(tmp_path.iterdir())


class CountdownEnv:
    """A two-agent parallel-API env: agent b leaves after 2 steps, agent a after 4."""

    def __init__(self, render_mode: str | None = "rgb_array") -> None:
        self.render_mode = render_mode
        self.agents: list[str] = []
        self.t = 0
        self.seen: list[Mapping[str, Any]] = []

    def reset(self, seed: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self.t = seed or 0
        self.agents = ["a", "b"]
        return {a: np.array([self.t]) for a in self.agents}, {}

    def step(self, actions: Mapping[str, Any]) -> tuple[dict[str, Any], ...]:
        assert set(actions) == set(self.agents)
        self.seen.append(dict(actions))
        self.t += 1
        obs = {a: np.array([self.t]) for a in self.agents}
        self.agents = [a for a, end in (("a", 4), ("b", 2)) if self.t < end]
        return obs, {}, {}, {}, {}

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None else frames(self.t + 1)[self.t]


def test_record_episode_plays_to_the_end_with_live_agents_only() -> None:
    env = CountdownEnv()
    got = record_episode(env, lambda obs: {a: int(o[0]) for a, o in obs.items()}, seed=0)
    assert len(got) == 5  # reset frame + 4 steps
    np.testing.assert_array_equal(got[-1][0, 0], PALETTE[4])
    assert env.seen == [{"a": 0, "b": 0}, {"a": 1, "b": 1}, {"a": 2}, {"a": 3}]


def test_record_episode_needs_rgb_array_and_an_ending() -> None:
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_episode(CountdownEnv(render_mode=None), lambda obs: dict.fromkeys(obs, 0))
    with pytest.raises(RuntimeError, match="did not end within max_steps=2"):
        record_episode(CountdownEnv(), lambda obs: dict.fromkeys(obs, 0), max_steps=2)


def test_step_labels_put_a_band_with_each_frames_step_above_it() -> None:
    plain = filmstrip(frames(41, height=40, width=300), count=5)
    labelled = filmstrip(frames(41, height=40, width=300), count=5, step_labels=True)
    band = labelled.shape[0] - plain.shape[0]
    assert band == round(1.6 * round(0.035 * 300)) and labelled.shape[1] == plain.shape[1]
    np.testing.assert_array_equal(labelled[band:], plain)  # the frames themselves are untouched
    for k in range(5):  # dark text over each of the five frames, white elsewhere in the band
        column = labelled[:band, k * 306 : k * 306 + 300]
        assert (column < 100).any() and (column[:, :60] == 255).all()
    assert not (labelled[:band, 300:306] < 255).any()  # nothing written over the gaps


def test_save_filmstrip_with_step_labels(tmp_path: Path) -> None:
    path = save_filmstrip(frames(10), tmp_path / "strip.png", step_labels=True)
    with Image.open(path) as png:
        assert png.size == (5 * 16 + 4 * 6, 12 + 16)
