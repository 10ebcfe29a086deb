"""The road frame (simcore.road_frame): road s <-> lane length <-> world round trips, the
lanes' real lengths, the pieces (approach, arc, exit) and the named errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lanechange.road_shape import road_to_world
from simcore.road_frame import RoadFrame, RoadFrameError

LANES, WIDTH, ARC = 4, 1.0, 12.0
CURVATURES = (0.08, -0.08, 0.125, -0.125)  # the sharpest: |curvature| * road width = 0.5


def frame(curvature: float, lanes: int = LANES, arc_length: float = ARC) -> RoadFrame:
    return RoadFrame(curvature, arc_length, WIDTH, lanes)


def road_points(count: int = 4000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Lanes and road s over the approach, the arc and the exit."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, LANES, count), rng.uniform(-25.0, ARC + 15.0, count)


@pytest.mark.parametrize("curvature", CURVATURES)
def test_s_lane_length_and_world_round_trips_are_exact(curvature: float) -> None:
    f = frame(curvature)
    lane, s = road_points()
    ell = f.lane_position(lane, s)
    np.testing.assert_allclose(f.road_position(lane, ell), s, rtol=0, atol=1e-12)
    x, y, heading = f.lane_to_world(lane, ell)
    back_s, back_d = f.to_road(x, y)
    np.testing.assert_allclose(back_s, s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back_d, f.lane_centre(lane), rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.lane_position(lane, back_s), ell, rtol=0, atol=1e-12)
    np.testing.assert_allclose(heading, f.heading(s), rtol=0, atol=1e-12)
    direct = f.to_world(f.road_position(lane, ell), f.lane_centre(lane))  # lane_to_world's shortcut agrees
    np.testing.assert_allclose(np.stack([x, y, heading]), np.stack(direct), rtol=0, atol=1e-12)


@pytest.mark.parametrize("curvature", [0.08, -0.08])
def test_the_pieces_are_the_approach_line_the_arc_and_the_exit_tangent(curvature: float) -> None:
    f = frame(curvature)
    radius = 1.0 / curvature
    lane, s = road_points()
    d = f.lane_centre(lane)
    x, y, heading = f.to_world(s, d)
    before, on_arc, past = s < 0.0, (s >= 0.0) & (s <= ARC), s > ARC
    # approach: the straight road along +x
    np.testing.assert_allclose(x[before], s[before], rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[before], d[before], rtol=0, atol=1e-12)
    assert np.all(heading[before] == 0.0)
    # arc: the lane's radius about the centre (0, R), the same points as lanechange.road_shape
    np.testing.assert_allclose(np.hypot(x[on_arc], y[on_arc] - radius), np.abs(radius - d[on_arc]), rtol=0, atol=1e-9)
    rx, ry, rh = road_to_world(s[on_arc], d[on_arc], curvature)
    np.testing.assert_allclose(np.stack([x[on_arc], y[on_arc], heading[on_arc]]), np.stack([rx, ry, rh]),
                               rtol=0, atol=1e-12)  # fmt: skip
    # exit: straight on from the arc's end along its end tangent, at the lane's offset
    ex, ey, eh = road_to_world(np.full(past.sum(), ARC), d[past], curvature)
    np.testing.assert_allclose(x[past], ex + (s[past] - ARC) * np.cos(eh), rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[past], ey + (s[past] - ARC) * np.sin(eh), rtol=0, atol=1e-12)
    np.testing.assert_allclose(heading[past], curvature * ARC, rtol=0, atol=0)


@pytest.mark.parametrize("curvature", [0.08, -0.125])
def test_lane_lengths_are_the_real_lengths_of_the_lane_centres(curvature: float) -> None:
    f = frame(curvature)
    s = np.linspace(-20.0, ARC + 8.0, 200_001)
    for k in range(LANES):
        x, y, _ = f.to_world(s, np.full_like(s, (k + 0.5) * WIDTH))
        polyline = np.hypot(np.diff(x), np.diff(y)).sum()
        assert f.lane_lengths(-20.0, ARC + 8.0)[k] == pytest.approx(polyline, rel=1e-9)
        assert f.lane_position(np.array(k), np.array(ARC + 8.0)) - f.lane_position(np.array(k), np.array(-20.0)) \
            == pytest.approx(polyline, rel=1e-9)  # fmt: skip
    g = 1.0 - curvature * (np.arange(LANES) + 0.5) * WIDTH
    np.testing.assert_allclose(f.lane_lengths(0.0, ARC), g * ARC, rtol=1e-15)


def test_a_half_circle_keeps_the_approach_and_the_exit_apart() -> None:
    f = RoadFrame(math.pi / ARC, ARC, 0.5 * WIDTH, 2)  # the exit runs back along -x, above the approach
    lane = np.array([0, 1, 0, 1])
    s = np.array([-30.0, -5.0, ARC + 5.0, ARC + 30.0])
    x, y, _ = f.lane_to_world(lane, f.lane_position(lane, s))
    assert np.all(x < 0.0)
    back_s, back_d = f.to_road(x, y)
    np.testing.assert_allclose(back_s, s, rtol=0, atol=1e-11)
    np.testing.assert_allclose(back_d, f.lane_centre(lane), rtol=0, atol=1e-11)


def test_a_straight_frame_is_the_identity() -> None:
    f = frame(0.0)
    lane, s = road_points(100)
    assert not f.curved
    np.testing.assert_array_equal(f.lane_position(lane, s), s)
    x, y, heading = f.to_world(s, f.lane_centre(lane))
    np.testing.assert_array_equal(x, s)
    assert np.all(heading == 0.0)
    np.testing.assert_array_equal(f.to_road(x, y)[0], s)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"curvature": float("nan")}, "'RoadFrame.curvature' = nan must be a finite number"),
        ({"curvature": 0.2}, "too sharp for a road 4 wide; allowed |curvature| <= 0.5 / road width = 0.125"),
        ({"curvature": 0.1, "arc_length": 40.0}, "bends the road through 4 rad; allowed |curvature| <= pi / arc"),
        ({"arc_length": -1.0}, "'RoadFrame.arc_length' = -1.0 must be finite and >= 0; allowed [0, inf)"),
        ({"lanes": 0}, "'RoadFrame.lanes' = 0 must be an integer >= 1"),
        ({"lane_width": 0.0}, "'RoadFrame.lane_width' = 0.0 must be finite and > 0"),
    ],
)
def test_bad_frames_are_named_errors(changes: dict[str, float], message: str) -> None:
    with pytest.raises(RoadFrameError) as caught:
        RoadFrame(**{"curvature": 0.08, "arc_length": ARC, "lane_width": WIDTH, "lanes": LANES, **changes})  # type: ignore[arg-type]
    assert message in str(caught.value)
