"""Network and routes generation: geometry, routes per level, the content-keyed cache."""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import sumolib

from sumo_scenarios import SumoError, load_scenario
from sumo_scenarios import network as net_module
from sumo_scenarios.network import ensure_network, network_dir, network_key


def test_network_geometry_is_the_paper_frame_scaled(cache_dir: Path) -> None:
    sf = load_scenario("C2")
    files = ensure_network(sf, cache_dir)
    net = sumolib.net.readNet(str(files.net))
    edge = net.getEdge("road")
    m = sf.units.metres_per_unit
    assert len(edge.getLanes()) == 4
    for index, lane in enumerate(edge.getLanes()):
        (x0, y0), (x1, y1) = lane.getShape()
        assert lane.getIndex() == index
        assert y0 == pytest.approx((index + 0.5) * m) and y1 == pytest.approx(y0)  # lane 0 at the bottom
        assert x0 == pytest.approx(-20.0 * m) and x1 == pytest.approx(20.0 * m)  # upstream .. length + downstream
        assert lane.getWidth() == pytest.approx(m)
        assert lane.getSpeed() == pytest.approx(2.0 * m)


def test_routes_per_level(cache_dir: Path) -> None:
    sf = load_scenario("C2")
    files = ensure_network(sf, cache_dir)
    assert sorted(files.routes) == ["heavy", "light", "medium", "none"]
    road_km = 40.0 * 3.5 / 1000.0
    for level, density in (("none", 0.0), ("light", 12.0), ("medium", 36.0), ("heavy", 60.0)):
        root = ET.parse(files.routes_for(level)).getroot()
        initial = root.findall("vehicle")
        flows = root.findall("flow")
        assert len(initial) == 4 * round(density * road_km)
        assert len(flows) == (4 if density else 0)
        for flow in flows:  # Poisson inflow at density x mean desired speed
            rate = float(flow.get("period", "")[4:-1])
            assert rate == pytest.approx(density * 3.6 * sf.mean_desired_speed() / 3600.0, rel=1e-6)
        types = {t.get("id"): t for t in root.findall("vType")}
        assert {"learned_bottom", "learned_top", "car", "van"} == set(types)
        assert float(types["learned_top"].get("length")) == pytest.approx(0.6 * 3.5)
        assert types["car"].get("carFollowModel") == "Krauss" and types["car"].get("sigma") == "0.5"
        assert types["van"].get("carFollowModel") == "IDM" and types["van"].get("delta") == "4"
    with pytest.raises(ValueError, match="no routes for traffic level 'rush'"):
        files.routes_for("rush")


def test_cache_is_reused_and_keyed_by_content(cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sf = load_scenario("C2")
    files = ensure_network(sf, cache_dir)
    stamp = files.net.stat().st_mtime_ns

    def no_netconvert(*args: object, **kwargs: object) -> None:
        raise AssertionError("netconvert must not run for a cached network")

    monkeypatch.setattr(subprocess, "run", no_netconvert)
    assert ensure_network(sf, cache_dir) == files
    assert files.net.stat().st_mtime_ns == stamp
    monkeypatch.undo()

    # the reward does not change the files; the road, the traffic and the car size do
    assert network_key(load_scenario("C2", {"reward": {"scale": 1.0}})) == network_key(sf)
    for overrides in ({"road": {"speed_limit": 2.5}}, {"traffic": {"levels": {"light": {"density": 5.0}}}},
                      {"shape": {"length": 0.5}}):  # fmt: skip
        assert network_key(load_scenario("C2", overrides)) != network_key(sf)
    changed = load_scenario("C2", {"road": {"lanes": 5}})
    other = ensure_network(changed, cache_dir)
    assert other.directory != files.directory and other.directory == network_dir(changed, cache_dir)
    assert len(sumolib.net.readNet(str(other.net)).getEdge("road").getLanes()) == 5
    leftovers = [p for p in cache_dir.iterdir() if p.name.startswith(".")]
    assert not leftovers, "temporary build directories must be renamed or removed"


def test_force_regenerates(cache_dir: Path) -> None:
    sf = load_scenario("C2-fixed")
    first = ensure_network(sf, cache_dir)
    first.net.write_text("corrupted")
    again = ensure_network(sf, cache_dir, force=True)
    assert again.net.read_text().startswith("<?xml")


def test_netconvert_failure_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(net_module, "sumo_tool", lambda name: "/bin/false")
    with pytest.raises(SumoError, match="netconvert failed for scenario 'C2'"):
        ensure_network(load_scenario("C2"), tmp_path)
    assert list(tmp_path.iterdir()) == [], "a failed build leaves nothing behind"


def test_a_lane_drop_is_one_edge_per_segment_with_lanes_from_the_bottom(cache_dir: Path) -> None:
    sf = load_scenario("merge")
    files = ensure_network(sf, cache_dir)
    net = sumolib.net.readNet(str(files.net))
    m = sf.units.metres_per_unit
    first, second = net.getEdge("road.0"), net.getEdge("road.1")
    assert (len(first.getLanes()), len(second.getLanes())) == (4, 3)
    for edge, (start, end) in ((first, (-20.0, 6.0)), (second, (6.0, 20.0))):  # upstream .. drop .. downstream
        for index, lane in enumerate(edge.getLanes()):
            (x0, y0), (x1, y1) = lane.getShape()
            assert y0 == pytest.approx((index + 0.5) * m) and y1 == pytest.approx(y0)  # lane k is the core's lane k
            assert x0 == pytest.approx(start * m) and x1 == pytest.approx(end * m)
    # lane k goes on as lane k; the dropped top lane leads nowhere (its traffic must change lanes)
    joins = sorted((c.getFromLane().getIndex(), c.getToLane().getIndex())
                   for connections in first.getOutgoing().values() for c in connections)
    assert joins == [(0, 0), (1, 1), (2, 2)]
    route = ET.parse(files.routes_for("medium")).getroot().find("route")
    assert route is not None and route.get("edges") == "road.0 road.1"
    # the initial traffic fills each segment's own lanes
    starts = {(v.get("departEdge"), v.get("departLane")) for v in ET.parse(files.routes_for("heavy")).getroot()
              .iter("vehicle")}
    assert ("1", "3") not in starts and ("0", "3") in starts and ("1", "2") in starts
