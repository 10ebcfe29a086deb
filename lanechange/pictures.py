"""Rollout pictures of the lane change: a GIF and a five-frame filmstrip of one episode.

Frames come from the PettingZoo view (:func:`lanechange.parallel_env`), drawn by
highway-env's viewer (:mod:`lanechange.render`); :mod:`simcore.pictures` plays the
episode and writes the files. The episode is driven by :func:`scripted_policy` (a
hand-written steering controller, not a learned policy: pictures of the scene without any
training run) or by uniform random actions; any ``policy_fn`` works the same way.
Pictures of *trained* policies are the evaluation's (:func:`evaluation.films.save_episode_pictures`,
``iamarl evaluate`` and ``python docs/make_pictures.py``).

``python -m lanechange.pictures --variant C2 --seed 1 --out-dir docs/images`` writes
``lanechange_C2.gif`` and ``lanechange_C2_filmstrip.png``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

import lanechange
from simcore.observation import ObservationLayout
from simcore.pictures import record_episode, save_filmstrip, save_gif

PolicyFn = Callable[[Mapping[str, np.ndarray]], dict[str, np.ndarray]]

# the bottom car lets the top car pass first, as in the paper's Figure 6
CRUISE_SPEED = {"bottom": 0.65, "top": 1.0, "main": 0.6, "ramp": 1.0}  # ... and the main car lets the ramp car merge


def scripted_policy(obs: Mapping[str, np.ndarray], max_aim: float = 0.5) -> dict[str, np.ndarray]:
    """Steer each car towards its goal at its cruise speed, slowing down near the goal.

    Reads only the own and goal parts of the shared observation layout: aims the heading
    at the goal (at most ``max_aim`` rad off the road's direction), sets the steering
    command ``w`` proportional to the heading error and the speed from the distance left,
    and returns the accelerations that reach those set points within about one step.
    """
    layout = ObservationLayout(0)
    actions = {}
    for agent, o in obs.items():
        own, goal = o[layout.own], o[layout.goal]
        v, w = own[2], own[3]
        heading = np.arctan2(own[5], own[4])
        dx, dy = goal[2], goal[3]
        aim = np.clip(np.arctan2(dy, max(dx, 0.5)), -max_aim, max_aim)
        w_target = np.clip(3.0 * (aim - heading), -1.0, 1.0)
        v_target = CRUISE_SPEED.get(agent, 0.7) * min(1.0, 0.3 + np.hypot(dx, dy) / 2.0)
        acceleration = np.clip((v_target - v) / 0.1, -1.0, 1.0)
        angular = np.clip((w_target - w) / 0.2, -1.0, 1.0)
        actions[agent] = np.array([acceleration, angular], dtype=np.float32)
    return actions


def random_policy(seed: int = 0) -> PolicyFn:
    """Uniform random actions in ``[-1, 1]^2`` for every car."""
    rng = np.random.default_rng(seed)

    def act(obs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {agent: rng.uniform(-1.0, 1.0, size=2).astype(np.float32) for agent in obs}

    return act


def record(
    variant: str = "C2",
    policy_fn: PolicyFn = scripted_policy,
    seed: int | None = 0,
    screen_width: int = 480,
    screen_height: int = 180,
    **config: Any,
) -> list[np.ndarray]:
    """Frames of one episode (reset frame, then one per step) of the PettingZoo view."""
    env = lanechange.parallel_env(
        variant, render_mode="rgb_array", screen_width=screen_width, screen_height=screen_height, **config
    )
    frames = record_episode(env, policy_fn, seed=seed)
    env.close()
    return frames


def write_pictures(frames: list[np.ndarray], out_dir: str | Path, stem: str, fps: float = 10.0) -> tuple[Path, Path]:
    """Write ``<stem>.gif`` and ``<stem>_filmstrip.png`` (five frames, each labelled with its step) into ``out_dir``."""
    out = Path(out_dir)
    gif = save_gif(frames, out / f"{stem}.gif", fps=fps)
    strip = save_filmstrip(frames, out / f"{stem}_filmstrip.png", count=5, step_labels=True)
    return gif, strip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="GIF and filmstrip of one lane-change episode")
    parser.add_argument("--variant", choices=lanechange.VARIANTS, default="C2")
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    parser.add_argument("--policy", choices=("scripted", "random"), default="scripted")
    parser.add_argument("--out-dir", type=Path, default=Path("docs/images"))
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--width", type=int, default=480, help="frame width (px)")
    parser.add_argument("--height", type=int, default=180, help="frame height (px)")
    parser.add_argument("--curvature", type=float, default=0.0, help="1 / radius of the road bottom edge (0: straight)")
    args = parser.parse_args(argv)
    policy = scripted_policy if args.policy == "scripted" else random_policy(args.seed)
    bend = {"curvature": args.curvature} if args.curvature else {}
    frames = record(args.variant, policy, seed=args.seed, screen_width=args.width, screen_height=args.height, **bend)
    stem = f"lanechange_{args.variant}" + (f"_curved_{args.curvature:g}" if args.curvature else "")
    gif, strip = write_pictures(frames, args.out_dir, stem, fps=args.fps)
    print(f"{len(frames)} frames -> {gif}, {strip}")
    return 0


if __name__ == "__main__":
    import os

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    raise SystemExit(main())
