"""Domain-independent pictures of episodes: record frames, save GIFs and filmstrips.

* :func:`record_episode` plays one episode of a PettingZoo-parallel-style env (such as
  :class:`simcore.adapters.ParallelView` with ``render_mode="rgb_array"``) and returns the
  rendered frames;
* :func:`save_gif` writes frames as an animated GIF;
* :func:`save_filmstrip` writes ``count`` evenly spaced frames side by side (the paper's
  Figures 5 and 6), first and last frame included; with ``step_labels`` a white band above
  each frame says which step it shows (frame ``k`` of :func:`record_episode` is the world
  after ``k`` steps, the reset frame is step 0).

Frames are RGB ``uint8`` arrays ``[H, W, 3]`` of equal size. Files are written atomically
(a temporary file in the target directory, then ``os.replace``) with Pillow.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from simcore.atomic import atomic_write

PolicyFn = Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]]


def _check_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    if len(frames) == 0:
        raise ValueError("frames is empty; need at least one [H, W, 3] uint8 frame")
    out = []
    shape = np.shape(frames[0])
    for i, frame in enumerate(frames):
        arr = np.asarray(frame)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise ValueError(f"frame {i} must be an [H, W, 3] uint8 array, got shape {arr.shape} dtype {arr.dtype}")
        if arr.shape != shape:
            raise ValueError(f"frame {i} has shape {arr.shape}, frame 0 has {shape}; frames must share one size")
        out.append(arr)
    return out


def _write_atomically(path: str | os.PathLike[str], image: Image.Image, image_format: str, **options: Any) -> Path:
    return atomic_write(path, lambda tmp: image.save(tmp, format=image_format, **options))


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float = 10.0) -> Path:
    """Write ``frames`` as a looping GIF at ``fps`` frames per second; returns the path."""
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    images = [Image.fromarray(f) for f in _check_frames(frames)]
    duration = max(round(1000.0 / fps), 10)  # GIF delays are in 10 ms units
    return _write_atomically(
        path, images[0], "GIF", save_all=True, append_images=images[1:], duration=duration, loop=0
    )


def filmstrip_indices(num_frames: int, count: int) -> np.ndarray:
    """``count`` evenly spaced frame indices from the first to the last (fewer if there are fewer frames)."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if num_frames < 1:
        raise ValueError("need at least one frame")
    return np.unique(np.round(np.linspace(0, num_frames - 1, min(count, num_frames))).astype(int))


def _font(size: int) -> Any:
    """Pillow's own scalable font at ``size`` px (its small bitmap font where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow < 10.1 or no FreeType
        return ImageFont.load_default()


def caption_band(texts: Sequence[str], width: int, gap: int) -> np.ndarray:
    """A white band over ``len(texts)`` frames of ``width`` px, ``gap`` apart, with ``texts[k]`` centred over
    frame ``k`` in letters of 3.5 % of the frame width (at least 10 px; the band is 1.6 letters high)."""
    size = max(10, round(0.035 * width))
    height = round(1.6 * size)
    total = len(texts) * width + (len(texts) - 1) * gap
    image = Image.new("RGB", (total, height), "white")
    draw = ImageDraw.Draw(image)
    font = _font(size)
    for k, text in enumerate(texts):
        centre = (k * (width + gap) + width / 2, height / 2)
        draw.text(centre, text, fill=(30, 30, 30), font=font, anchor="mm")
    return np.asarray(image)


def filmstrip(frames: Sequence[np.ndarray], count: int = 5, gap: int = 6, *, step_labels: bool = False) -> np.ndarray:
    """The filmstrip image: ``count`` evenly spaced frames side by side, ``gap`` white pixels apart;
    ``step_labels``: "step k" above each frame (:func:`caption_band`)."""
    checked = _check_frames(frames)
    if gap < 0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    indices = filmstrip_indices(len(checked), count)
    picked = [checked[i] for i in indices]
    height, width, _ = picked[0].shape
    strip = np.full((height, len(picked) * width + (len(picked) - 1) * gap, 3), 255, dtype=np.uint8)
    for k, frame in enumerate(picked):
        left = k * (width + gap)
        strip[:, left : left + width] = frame
    if step_labels:
        band = caption_band([f"step {i}" for i in indices], width, gap)
        strip = np.concatenate([band, strip], axis=0)
    return strip


def save_filmstrip(
    frames: Sequence[np.ndarray], path: str | os.PathLike[str], count: int = 5, *, step_labels: bool = False
) -> Path:
    """Write :func:`filmstrip` of ``frames`` as a PNG; returns the path."""
    return _write_atomically(path, Image.fromarray(filmstrip(frames, count, step_labels=step_labels)), "PNG")


def record_episode(
    env: Any, policy_fn: PolicyFn, seed: int | None = None, max_steps: int = 100_000
) -> list[np.ndarray]:
    """Play one episode and return its frames (the reset frame, then one per step).

    ``env`` follows PettingZoo's parallel API (``reset(seed=)``, ``step(actions)``,
    ``agents``, ``render()``) and was made with ``render_mode="rgb_array"``. ``policy_fn``
    maps the observations of the agents still in play to their actions.
    """
    obs, _ = env.reset(seed=seed)
    frames = [_render(env)]
    for _ in range(max_steps):
        if not env.agents:
            return frames
        live = {agent: obs[agent] for agent in env.agents}
        obs, *_ = env.step(policy_fn(live))
        frames.append(_render(env))
    if env.agents:
        raise RuntimeError(f"episode did not end within max_steps={max_steps}")
    return frames


def _render(env: Any) -> np.ndarray:
    frame = env.render()
    if frame is None:
        raise ValueError("env.render() returned None; make the env with render_mode='rgb_array'")
    return np.asarray(frame)
