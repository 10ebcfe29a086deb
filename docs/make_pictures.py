"""Regenerate the README's pictures of trained policies from run folders.

Usage (after the acceptance runs of ``benchmarks/trainer_acceptance.py``)::

    python docs/make_pictures.py runs/acceptance-R2-iatrpo-s0:docs/images/robotnav_R2 \
        runs/acceptance-C2-fixed-iatrpo-s0:docs/images/lanechange_C2-fixed_iatrpo

Each ``RUN:STEM`` writes ``STEM-filmstrip.png`` (each frame labelled with its step) and
``STEM.gif`` of the first successful episode from seed 0 on (see
:func:`evaluation.films.save_episode_pictures`). The committed pictures come from the
seed-0 runs of the paper reproduction (about 11 s on 2 cores)::

    python docs/make_pictures.py results/paper-reproduction/runs/R2-iatrpo-s0:docs/images/robotnav_R2 \
        results/paper-reproduction/runs/C2-fixed-iatrpo-s0:docs/images/lanechange_C2-fixed_iatrpo

The scripted lane change without a trained policy (``lanechange_C2*``) is
``python -m lanechange.pictures --variant C2 --seed 1 --out-dir docs/images``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from evaluation.films import save_episode_pictures
from evaluation.protocols import scenario_of
from trainers.policy import load_run


def main(pairs: list[str]) -> int:
    if not pairs:
        print(__doc__)
        return 2
    for pair in pairs:
        run_dir, sep, stem = pair.partition(":")
        if not sep or not stem:
            raise SystemExit(f"expected RUN:STEM, got {pair!r}")
        run = load_run(run_dir)
        paths, seed, success = save_episode_pictures(scenario_of(run), run.policies, Path(stem), seed=0)
        print(f"{run_dir}: seed {seed} ({'success' if success else 'no success'}) -> {', '.join(map(str, paths))}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
