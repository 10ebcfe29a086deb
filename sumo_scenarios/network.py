"""SUMO network and routes of a scenario file, generated with ``netconvert`` into a cache.

:func:`ensure_network` writes the plain-XML road (two dead-end nodes, one straight edge of
``lanes`` lanes; a road of several segments, :mod:`lanechange.segments`, has one edge per
segment, ``road.0``, ``road.1``, ..., each with its own lanes laid from the road's bottom
edge up, joined lane k to lane k at nodes of zero radius, so a dropped lane leads nowhere
and SUMO's vehicles leave it by their lane-change model; on a curved road every edge's shape
is its stretch of the arc, :func:`road_path`) and runs ``netconvert`` from the
``eclipse-sumo`` package, then writes one routes file per traffic level. Everything goes into
``<cache>/<scenario name>-<hash>/``, where the hash covers exactly what the files depend
on (units, road, learned-car footprint and limits, traffic, SUMO options, the SUMO
version and :data:`GENERATOR_VERSION`), so editing a scenario file regenerates its
network and an unchanged one is reused. A directory is built under a temporary name and
renamed into place, so a crash or a concurrent process never leaves half a network.

The cache root is, in order: the ``cache_dir`` argument, ``$IAMARL_SUMO_CACHE``,
``$XDG_CACHE_HOME/iamarl/sumo``, ``~/.cache/iamarl/sumo``.

Frame: SUMO metres are the paper frame scaled, ``x_m = x * metres_per_unit``,
``y_m = y * metres_per_unit``. The course ``[0, length] x [0, lanes * lane_width]`` is
the middle of the edge ``road``, which starts ``upstream`` before it and ends
``downstream`` after it; SUMO lane ``i`` (0 = rightmost, at the bottom when driving
east) is the paper's lane ``i``.

Routes (per level): the vTypes of the learned cars (``learned_<agent>``, one per car, moved by
TraCI, no randomness), the traffic vTypes and their ``vTypeDistribution`` ``traffic``,
the route ``road``, initial vehicles at ``depart=0`` placed by SUMO at random free
positions of each lane (``density x road length``, when the level ``populate``s), and
one inflow per lane (``period="exp(rate)"`` for Poisson arrivals, or evenly spaced).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import math
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lanechange.road_shape import road_to_world
from lanechange.scenario import agent_colour
from lanechange.segments import segment_starts
from simcore.config import to_dict
from simcore.road_frame import RoadFrame
from sumo_scenarios.backend import SumoError, sumo_environment, sumo_tool
from sumo_scenarios.scenario_file import ScenarioFile

GENERATOR_VERSION = 1
"""Bump when the generated files change for the same scenario content."""

EDGE = "road"
ROUTE = "road"
TRAFFIC_DISTRIBUTION = "traffic"
LEARNED_COLOURS = {"bottom": "1,0.5,0", "top": "0.12,0.47,0.71"}  # matplotlib tab:orange, tab:blue


def learned_colour(name: str, index: int) -> str:
    """SUMO's ``r,g,b`` of a learned car: C2's two exactly as before, others from the car's
    matplotlib colour (:func:`lanechange.scenario.agent_colour`)."""
    if name in LEARNED_COLOURS:
        return LEARNED_COLOURS[name]
    from matplotlib.colors import to_rgb

    return ",".join(f"{c:.3g}" for c in to_rgb(agent_colour(name, index)))
FLOW_END = 1.0e7  # s: flows run for the whole simulation


@dataclass(frozen=True)
class NetworkFiles:
    """Paths of a generated scenario."""

    directory: Path
    net: Path
    routes: dict[str, Path]

    def routes_for(self, level: str) -> Path:
        if level not in self.routes:
            raise ValueError(f"no routes for traffic level {level!r}; levels: {sorted(self.routes)}")
        return self.routes[level]


def sumo_version() -> str:
    """Version of the installed ``eclipse-sumo`` package ("unknown" if it is not a wheel)."""
    try:
        return importlib.metadata.version("eclipse-sumo")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def cache_root(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """Where generated networks live (see the module docstring for the lookup order)."""
    if cache_dir is not None:
        return Path(cache_dir)
    if os.environ.get("IAMARL_SUMO_CACHE"):
        return Path(os.environ["IAMARL_SUMO_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "iamarl" / "sumo"


def network_key(scenario: ScenarioFile) -> str:
    """Hash of everything the generated files depend on (hex, 16 characters)."""
    content = scenario.to_dict()
    relevant = {
        "units": content["units"],
        "road": content["road"],
        "agents": {"shape": content["agents"]["shape"], "kinematics": content["agents"]["kinematics"],
                   "names": list(scenario.lane_change.agent_names)},
        "traffic": content["traffic"],
        "sumo": content["sumo"],
        "sumo_version": sumo_version(),
        "generator": GENERATOR_VERSION,
    }
    blob = json.dumps(relevant, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def network_dir(scenario: ScenarioFile, cache_dir: str | os.PathLike[str] | None = None) -> Path:
    return cache_root(cache_dir) / f"{scenario.name}-{network_key(scenario)}"


def _files_in(directory: Path, scenario: ScenarioFile) -> NetworkFiles:
    return NetworkFiles(
        directory=directory,
        net=directory / "road.net.xml",
        routes={name: directory / f"{name}.rou.xml" for name in scenario.level_names},
    )


def ensure_network(
    scenario: ScenarioFile, cache_dir: str | os.PathLike[str] | None = None, *, force: bool = False
) -> NetworkFiles:
    """The scenario's network and routes, generated if not cached (or if ``force``)."""
    final = network_dir(scenario, cache_dir)
    files = _files_in(final, scenario)
    complete = (final / "manifest.json").is_file()
    if complete and not force:
        return files
    final.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
    try:
        write_network(scenario, work)
        work.chmod(0o755)  # mkdtemp makes it private; a cache entry is ordinary
        if force and final.exists():
            shutil.rmtree(final)
        try:
            os.rename(work, final)
        except OSError:
            if not (final / "manifest.json").is_file():
                raise
            # another process finished the same network first: use theirs
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return files


def write_network(scenario: ScenarioFile, directory: Path) -> None:
    """Write nodes, edges, the netconvert network, routes per level and a manifest."""
    directory = Path(directory)
    m = scenario.units.metres_per_unit
    lane = scenario.lane_change
    segments = lane.road_segments
    bounds = segment_bounds(scenario)
    ids = edge_ids(scenario)
    node_ids = ["in", *(f"j{i}" for i in range(1, len(segments))), "out"]
    centre = centre_line(scenario)  # paper units; its ends are the road's ends
    nodes = ET.Element("nodes")
    for node, x in zip(node_ids, bounds, strict=True):
        if node in ("in", "out"):
            nx, ny = centre[0] if node == "in" else centre[-1]
            ET.SubElement(nodes, "node", id=node, x=_num(nx * m), y=_num(ny * m), type="dead_end")
        else:  # a junction between segments, on the road's centre line
            jx, jy, _ = road_to_world(np.array(x), np.array(0.5 * lane.road_width), lane.curvature)
            ET.SubElement(nodes, "node", id=node, x=_num(float(jx) * m), y=_num(float(jy) * m), type="priority",
                          radius="0")
    edges = ET.Element("edges")
    for index, segment in enumerate(segments):
        attributes = {
            "id": ids[index],
            "from": node_ids[index],
            "to": node_ids[index + 1],
            "numLanes": str(segment.lanes),
            "speed": _num(scenario.units.speed_to_si(scenario.road.speed_limit)),
            "width": _num(lane.lane_width * m),
            "spreadType": "center",
        }
        if segment.lanes != lane.lanes or lane.curvature != 0.0:
            # its lanes from the road's bottom edge up, as the core's; on a curved road its stretch of the arc
            d = 0.5 * lane.road_width if segment.lanes == lane.lanes else 0.5 * segment.lanes * lane.lane_width
            path = road_path(scenario, d, bounds[index], bounds[index + 1])
            attributes["shape"] = " ".join(f"{_num(x * m)},{_num(y * m)}" for x, y in path)
        ET.SubElement(edges, "edge", attrib=attributes)
    _write_xml(nodes, directory / "road.nod.xml")
    _write_xml(edges, directory / "road.edg.xml")
    command = [
        sumo_tool("netconvert"),
        "--node-files", str(directory / "road.nod.xml"),
        "--edge-files", str(directory / "road.edg.xml"),
        "--output-file", str(directory / "road.net.xml"),
        "--offset.disable-normalization", "true",
        "--no-turnarounds", "true",
        "--no-internal-links", "true",
    ]  # fmt: skip
    if len(segments) > 1:  # lane k joins lane k (netconvert alone would shift them at a drop)
        connections = ET.Element("connections")
        for index in range(len(segments) - 1):
            for k in range(min(segments[index].lanes, segments[index + 1].lanes)):
                ET.SubElement(connections, "connection", attrib={
                    "from": ids[index], "to": ids[index + 1], "fromLane": str(k), "toLane": str(k)})
        _write_xml(connections, directory / "road.con.xml")
        command += ["--connection-files", str(directory / "road.con.xml")]
    result = subprocess.run(command, capture_output=True, text=True, env=sumo_environment(), check=False)
    if result.returncode != 0 or not (directory / "road.net.xml").is_file():
        raise SumoError(
            f"netconvert failed for scenario {scenario.name!r} (exit {result.returncode}):\n"
            f"{result.stderr.strip() or result.stdout.strip()}"
        )
    for level in scenario.level_names:
        _write_xml(routes_xml(scenario, level), directory / f"{level}.rou.xml")
    manifest = {
        "scenario": scenario.name,
        "source": scenario.source,
        "key": network_key(scenario),
        "content_hash": scenario.content_hash(),
        "sumo_version": sumo_version(),
        "generator": GENERATOR_VERSION,
        "levels": list(scenario.level_names),
    }
    (directory / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


ARC_STEP = 0.25
"""Paper units between the points of a curved road's shape in SUMO (the polyline's largest
gap from the arc is ``ARC_STEP**2 / (8 R)``: 0.001 units at a radius of 8)."""


def centre_line(scenario: ScenarioFile) -> list[tuple[float, float]]:
    """The SUMO road's centre line (paper units, d = road width / 2), from its upstream to its
    downstream end (:func:`road_path`)."""
    return road_path(scenario, 0.5 * scenario.lane_change.road_width, scenario.road_start, scenario.road_end)


def road_path(scenario: ScenarioFile, d: float, s_from: float, s_to: float) -> list[tuple[float, float]]:
    """The line at distance ``d`` from the road's bottom edge between road coordinates
    ``s_from`` and ``s_to`` (paper units): two points on a straight road; on a curved one,
    the road of :class:`simcore.road_frame.RoadFrame` (the batched traffic's road): the
    straight upstream approach (when ``s_from`` < 0), the course's arc every :data:`ARC_STEP`,
    and the straight downstream road along the arc's end tangent (when ``s_to`` is past the course)."""
    lane = scenario.lane_change
    if lane.curvature == 0.0:
        return [(s_from, d), (s_to, d)]
    arc_from, arc_to = max(s_from, 0.0), min(s_to, lane.road_length)
    arc = np.linspace(arc_from, arc_to, max(2, math.ceil((arc_to - arc_from) / ARC_STEP) + 1))
    approach = [s_from] if s_from < 0 else []
    exit_ = [s_to] if s_to > lane.road_length else []
    s = np.concatenate([approach, arc, exit_])
    frame = RoadFrame(lane.curvature, lane.road_length, lane.lane_width, lane.lanes)
    x, y, _ = frame.to_world(s, np.full_like(s, d))
    return list(zip(x.tolist(), y.tolist(), strict=True))


def segment_bounds(scenario: ScenarioFile) -> list[float]:
    """The x (paper units) where SUMO's road segments meet, from the upstream end to the
    downstream end: the first segment includes the upstream road, the last the downstream."""
    return [scenario.road_start, *segment_starts(scenario.lane_change.road_segments)[1:], scenario.road_end]


def edge_ids(scenario: ScenarioFile) -> list[str]:
    """The road's edges in driving order: :data:`EDGE` for a road of one segment, else
    ``road.0``, ``road.1``, ... (one per segment; the first includes the upstream road,
    the last the downstream road)."""
    count = len(scenario.lane_change.road_segments)
    return [EDGE] if count == 1 else [f"{EDGE}.{i}" for i in range(count)]


def routes_xml(scenario: ScenarioFile, level_name: str) -> ET.Element:
    """The routes of one traffic level (see the module docstring)."""
    units = scenario.units
    lane = scenario.lane_change
    m = units.metres_per_unit
    root = ET.Element("routes")
    accel = lane.kinematics.max_acceleration * m / units.seconds_per_unit**2
    for index, agent in enumerate(lane.agent_names):
        ET.SubElement(
            root,
            "vType",
            id=f"learned_{agent}",
            vClass="passenger",
            length=_num(lane.shape.length * m),
            width=_num(lane.shape.width * m),
            minGap="0",
            maxSpeed=_num(units.speed_to_si(lane.kinematics.v_max)),
            accel=_num(accel),
            decel=_num(accel),
            sigma="0",
            speedDev="0",
            color=learned_colour(agent, index),
        )
    for vtype in scenario.vehicle_types:
        ET.SubElement(root, "vType", _vtype_attributes(vtype))
    if scenario.vehicle_types:
        ET.SubElement(
            root,
            "vTypeDistribution",
            id=TRAFFIC_DISTRIBUTION,
            vTypes=" ".join(t.id for t in scenario.vehicle_types),
            probabilities=" ".join(_num(t.share) for t in scenario.vehicle_types),
        )
    ET.SubElement(root, "route", id=ROUTE, edges=" ".join(edge_ids(scenario)))
    level = scenario.level(level_name)
    if level.populate:
        densities = scenario.per_lane(level.density)
        segments = lane.road_segments
        bounds = segment_bounds(scenario)
        for index, segment in enumerate(segments):  # one segment: the whole road, as before segments
            road_km = (bounds[index + 1] - bounds[index]) * m / 1000.0
            for lane_index, density in enumerate(densities[: segment.lanes]):
                for k in range(round(density * road_km)):
                    attributes = {
                        "id": f"init.{lane_index}.{k}" if len(segments) == 1 else f"init.{index}.{lane_index}.{k}",
                        "type": TRAFFIC_DISTRIBUTION,
                        "route": ROUTE,
                        "depart": "0",
                        "departLane": str(lane_index),
                        "departPos": "random_free",
                        "departSpeed": "desired",
                    }
                    if len(segments) > 1:
                        attributes["departEdge"] = str(index)
                    ET.SubElement(root, "vehicle", attrib=attributes)
    for lane_index, per_hour in enumerate(scenario.inflow(level_name)):
        if per_hour <= 0.0:
            continue
        rate = per_hour / 3600.0
        period = f"exp({_num(rate)})" if level.insertion == "poisson" else _num(1.0 / rate)
        ET.SubElement(
            root,
            "flow",
            id=f"inflow.{lane_index}",
            type=TRAFFIC_DISTRIBUTION,
            route=ROUTE,
            begin="0",
            end=_num(FLOW_END),
            departLane=str(lane_index),
            departPos="base",
            departSpeed="desired",
            period=period,
        )
    return root


def _vtype_attributes(vtype: object) -> dict[str, str]:
    t = to_dict(vtype)
    attrs = {
        "id": t["id"],
        "vClass": "passenger",
        "carFollowModel": t["car_follow_model"],
        "laneChangeModel": t["lane_change_model"],
        "length": _num(t["length"]),
        "width": _num(t["width"]),
        "minGap": _num(t["min_gap"]),
        "accel": _num(t["accel"]),
        "decel": _num(t["decel"]),
        "emergencyDecel": _num(t["emergency_decel"]),
        "tau": _num(t["tau"]),
        "maxSpeed": _num(t["max_speed"]),
        "speedFactor": _num(t["speed_factor"]),
        "speedDev": _num(t["speed_dev"]),
        "lcStrategic": _num(t["lc_strategic"]),
        "lcCooperative": _num(t["lc_cooperative"]),
        "lcSpeedGain": _num(t["lc_speed_gain"]),
        "lcKeepRight": _num(t["lc_keep_right"]),
        "lcAssertive": _num(t["lc_assertive"]),
        "color": "0.6,0.6,0.6",
    }
    if t["car_follow_model"] == "Krauss":
        attrs["sigma"] = _num(t["sigma"])
    else:
        attrs["delta"] = _num(t["delta"])
    return attrs


def _num(value: float) -> str:
    """A number as SUMO reads it, without float noise (``repr`` round-trips exactly)."""
    return f"{float(value):.10g}"


def _write_xml(root: ET.Element, path: Path) -> None:
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
