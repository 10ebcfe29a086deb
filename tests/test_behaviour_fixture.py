"""Behaviour kept: the recorded trajectories of every env and host replay on today's code.

``tests/fixtures/trajectories.npz`` was recorded by the code named in its ``meta/revision``
(see :mod:`tests.fixtures.trajectories`) on the CPU kind in its ``meta/cpu``
(:func:`~tests.fixtures.trajectories.cpu_kind`). On the same kind of CPU with the same numpy
(and SUMO) release every array must come back bit for bit. Elsewhere float rounding of
numpy's (and SUMO's) maths may differ in the last bits, so there the floats are compared
to 1e-6 and the episode events exactly, except the batched traffic cases: there a last-bit
difference in a learned car's position can flip a lane change (MOBIL's thresholds) and the
traffic then takes another course, so they replay only on the CPU kind and numpy that
recorded them (skipped elsewhere, saying so). A SUMO case recorded with another SUMO release is
skipped (SUMO's traffic model, not only rounding, changes between releases).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.fixtures.trajectories import FIXTURE, cases, cpu_kind, sumo_version

RECORDED = np.load(FIXTURE)
SAME_MACHINE = str(RECORDED["meta/cpu"]) == cpu_kind() and str(RECORDED["meta/numpy"]) == np.__version__


@pytest.mark.parametrize("case", sorted(cases()))
def test_recorded_trajectories_replay(case: str) -> None:
    if case.startswith("sumo/"):
        pytest.importorskip("libsumo")
        if str(RECORDED["meta/sumo"]) != sumo_version():
            pytest.skip(f"recorded with SUMO {RECORDED['meta/sumo']}, installed {sumo_version()}")
    if case.startswith("batched-traffic/") and not SAME_MACHINE:
        pytest.skip(f"recorded on {RECORDED['meta/cpu']} with numpy {RECORDED['meta/numpy']}; traffic replays bit for "
                    "bit only there (a last-bit difference can flip a lane change)")
    replay = cases()[case]()
    recorded = {key.split("/", 2)[2]: RECORDED[key] for key in RECORDED.files if key.startswith(case + "/")}
    assert set(replay) == set(recorded)
    for name, expected in recorded.items():
        got = replay[name]
        assert got.shape == expected.shape, f"{case}/{name}: shape {got.shape} != recorded {expected.shape}"
        if SAME_MACHINE or expected.dtype == bool:
            np.testing.assert_array_equal(got, expected, err_msg=f"{case}/{name}")
        else:
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6, err_msg=f"{case}/{name}")
