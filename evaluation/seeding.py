"""The evaluation's one seeding rule: every seed an evaluation uses is derived from its seed and an index.

``derived_seed(seed, k)`` is the first 32-bit word of ``numpy.random.SeedSequence([seed, k])``.
The batched protocol (:mod:`evaluation.rollout`) seeds its chunk ``k`` of episodes with it,
the SUMO plug-in (:mod:`evaluation.sumo.levels`) its episode ``k``; so an evaluation's
episodes depend only on its arguments, and two policies evaluated with the same arguments
meet the same starts and noise (common random numbers).
"""

from __future__ import annotations

import numpy as np


def derived_seed(seed: int, index: int) -> int:
    """The seed of item ``index`` (a chunk, an episode) of an evaluation with seed ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])
