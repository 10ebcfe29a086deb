"""The SUMO host with N learned cars (C3, C4): one SUMO vehicle and vType per car, the
shipped C3/C4 files, the others part of N - 1 slots (and K = N - 1 when traffic is
observed), finished cars leave SUMO by their own ids. Parity with the batched twin:
``test_sumo_parity.py``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sumo_scenarios
from lanechange.scenario import VARIANT_CARS
from simcore.observation import ObservationLayout
from sumo_scenarios.env import VEHICLE_IDS, vehicle_ids
from sumo_scenarios.network import routes_xml


@pytest.mark.parametrize("variant", ["C3", "C4"])
def test_shipped_file_and_routes_have_one_learned_vtype_per_car(variant: str) -> None:
    sf = sumo_scenarios.load_scenario(variant)
    names = tuple(car.name for car in VARIANT_CARS[variant])
    assert sf.lane_change.agent_names == names and sf.level_names == sumo_scenarios.TRAFFIC_LEVELS
    learned = [v.get("id") for v in routes_xml(sf, "medium").iter("vType") if v.get("id", "").startswith("learned_")]
    assert learned == [f"learned_{name}" for name in names]
    colours = [v.get("color") for v in routes_xml(sf, "medium").iter("vType") if v.get("id") in learned]
    assert len(set(colours)) == len(names)
    # C2 keeps its two vTypes and colours
    c2 = [(v.get("id"), v.get("color")) for v in routes_xml(sumo_scenarios.load_scenario("C2"), "none").iter("vType")]
    assert c2[:2] == [("learned_bottom", "1,0.5,0"), ("learned_top", "0.12,0.47,0.71")]
    assert vehicle_ids(("bottom", "top")) == VEHICLE_IDS


def test_c4_in_sumo_traffic_drives_four_cars(cache_dir: Path) -> None:
    env = sumo_scenarios.parallel_env("C4", "medium", cache_dir=str(cache_dir))
    try:
        obs, _ = env.reset(seed=3)
        ids = set(env.simulation.api.vehicle.getIDList())
        assert {"learned.bottom", "learned.lower", "learned.upper", "learned.top"} <= ids
        assert all(o.shape == (ObservationLayout(3).size,) for o in obs.values()) and len(obs) == 4
        assert env.traffic.count > 5
        # drive the bottom car off the road: it leaves SUMO by its own id, the others stay
        for _ in range(40):
            actions = {a: np.array([0.3, 0.0]) for a in env.agents}
            if "bottom" in env.agents:
                actions["bottom"] = np.array([1.0, -1.0])
            env.step(actions)
            if "bottom" not in env.agents:
                break
        assert "bottom" not in env.agents
        ids = set(env.simulation.api.vehicle.getIDList())
        assert "learned.bottom" not in ids
        assert {f"learned.{a}" for a in env.agents} <= ids
        np.testing.assert_allclose(env.sumo_positions()[env.in_sumo], env.cars[0, env.in_sumo, :2], atol=1e-9)
    finally:
        env.close()


def test_observed_traffic_defaults_to_n_minus_one_slots(cache_dir: Path) -> None:
    env = sumo_scenarios.parallel_env("C3", "light", cache_dir=str(cache_dir), traffic_config={"observe": True})
    try:
        assert env.lane.num_observed_others == 2
        obs, _ = env.reset(seed=0)
        assert next(iter(obs.values())).shape == (ObservationLayout(2).size,)
    finally:
        env.close()


def test_the_episode_table_has_a_reached_column_per_car(tmp_path: Path, cache_dir: Path) -> None:
    from evaluation.sumo.levels import evaluate_policies
    from evaluation.sumo.report import write_sumo_report

    class Still:
        def act(self, obs: np.ndarray, *, deterministic: bool = True) -> np.ndarray:
            return np.zeros((len(obs), 2))

    sf = sumo_scenarios.load_scenario("C3", {"max_steps": 3})
    results = evaluate_policies(sf, [Still(), Still(), Still()], ["none"], 1, cache_dir=str(cache_dir), baseline=False)
    paths = write_sumo_report(results, tmp_path, title="C3")
    header = paths["episodes"].read_text().splitlines()[0].split(",")
    assert [c for c in header if c.startswith("reached_")] == ["reached_bottom", "reached_middle", "reached_top"]
