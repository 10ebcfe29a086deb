"""Filmstrips and GIFs of final policies, drawn by each domain's own renderer.

:func:`save_episode_pictures` plays one episode of a scenario in the PettingZoo view
(:class:`simcore.adapters.ParallelView`, ``render_mode="rgb_array"``), drawn by the
renderer of the scenario's domain (:meth:`simcore.domain.Domain.renderer`), with the
given policies and writes it with :mod:`simcore.pictures` as a five-frame filmstrip (the
paper's Figures 2 and 3), each frame labelled with its step, and a GIF. The episode is the first of seeds
``seed, seed + 1, ...`` (at most ``tries``) in which every agent reaches its goal, found
first without rendering; if none succeeds the last one tried is drawn and the caller is
told so. The view's one-env batch draws its own random numbers, so this episode is not
one of the batched evaluation's episodes.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.protocols import Policy
from simcore.adapters import ParallelView
from simcore.domain import domain_of
from simcore.pictures import record_episode, save_filmstrip, save_gif
from simcore.scenario import Scenario


def _view(scenario: Scenario, render_mode: str | None) -> ParallelView:
    # frames only, never a window: keep pygame (highway-env's viewer) headless
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    domain = domain_of(scenario.name)
    renderer = domain.renderer(scenario) if render_mode is not None else None
    name = f"{domain.name}_{scenario.name}_v0"
    return ParallelView(scenario, render_mode=render_mode, render_fn=renderer, name=name)


def _policy_fn(policies: Sequence[Policy], agents: Sequence[str]) -> Any:
    by_name = dict(zip(agents, policies, strict=True))

    def act(live: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: by_name[a].act(np.asarray(o, dtype=np.float64)[None])[0] for a, o in live.items()}

    return act


def _close(view: Any) -> None:
    """Close a view that holds resources (a SUMO simulation); the batched views need none."""
    close = getattr(view, "close", None)
    if close is not None:
        close()


def _succeeds(view: Any, act: Any, seed: int) -> bool:
    obs, _ = view.reset(seed=seed)
    success = False
    while view.agents:
        obs, _, _, _, infos = view.step(act({a: obs[a] for a in view.agents}))
        success = any(bool(i.get("success", False)) for i in infos.values()) or success
    return success


def save_episode_pictures(
    scenario: Scenario,
    policies: Sequence[Policy],
    stem: Path,
    *,
    seed: int = 0,
    tries: int = 10,
    gif: bool = True,
    gif_stride: int = 2,
) -> tuple[list[Path], int, bool]:
    """Write ``<stem>-filmstrip.png`` and (``gif``) ``<stem>.gif``; returns (paths, seed, success)."""
    return film_episode(lambda mode: _view(scenario, mode), policies, stem, scenario.kinematics.dt, seed=seed,
                        tries=tries, gif=gif, gif_stride=gif_stride)


def film_episode(
    make_view: Any,
    policies: Sequence[Policy],
    stem: Path,
    dt: float,
    *,
    seed: int = 0,
    tries: int = 10,
    gif: bool = True,
    gif_stride: int = 2,
) -> tuple[list[Path], int, bool]:
    """:func:`save_episode_pictures` in any host: ``make_view(render_mode)`` builds a
    PettingZoo parallel env (``None``: no frames, to find a successful seed; ``"rgb_array"``:
    the filmed one) whose agents act with ``policies``; ``dt`` is its time step."""
    if tries < 1 or gif_stride < 1:
        raise ValueError(f"tries and gif_stride must be >= 1, got {tries} and {gif_stride}")
    probe = make_view(None)
    act = _policy_fn(policies, probe.possible_agents)
    chosen, success = seed + tries - 1, False
    for s in range(seed, seed + tries):
        if _succeeds(probe, act, s):
            chosen, success = s, True
            break
    _close(probe)
    filmed = make_view("rgb_array")
    try:
        frames = record_episode(filmed, act, seed=chosen)
    finally:
        _close(filmed)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [save_filmstrip(frames, stem.with_name(f"{stem.name}-filmstrip.png"), step_labels=True)]
    if gif:
        # every stride-th frame (and the last) at 1 / (stride dt) fps: real time, a smaller file
        keep = list(range(0, len(frames), gif_stride))
        if keep[-1] != len(frames) - 1:
            keep.append(len(frames) - 1)
        fps = 1.0 / (gif_stride * dt)
        paths.append(save_gif([frames[i] for i in keep], stem.with_suffix(".gif"), fps=fps))
    return paths, chosen, success
