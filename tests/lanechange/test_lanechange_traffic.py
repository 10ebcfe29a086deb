"""Background traffic wired into the lane change: ``batched_env(..., traffic=LEVEL)`` and
everything built from the config (registry, views), the scenario file's levels, the
default without traffic unchanged, and the SUMO host's observation layout."""

from __future__ import annotations

import numpy as np
import pytest

import lanechange
from lanechange.scenario import SCENARIO_DIR, shipped_traffic
from simcore.entities import NoEntities
from simcore.registry import make_batched
from simcore.traffic import BatchedTraffic, TrafficConfigError
from simcore.traffic_file import load_traffic_spec


def test_the_level_comes_from_the_variants_scenario_file() -> None:
    env = lanechange.batched_env("C2", 4, seed=0, traffic="medium")
    provider = env.provider
    assert isinstance(provider, BatchedTraffic)
    spec = load_traffic_spec(SCENARIO_DIR / "C2.toml")
    config = provider.config
    # 36 vehicles per km and lane on 20 + 12 + 8 units of 3.5 m: round(5.04) = 5 per lane
    assert config.lane_density == pytest.approx((36.0 * 3.5 / 1000.0,) * 4)
    assert config.lane_counts == (5, 5, 5, 5)
    assert (config.road_start, config.road_end) == (-20.0, 20.0)
    assert [t.name for t in config.vehicle_types] == [t.id for t in spec.vehicle_types] == ["car", "van"]
    van = config.vehicle_types[1]
    assert van.length == pytest.approx(6.0 / 3.5) and van.time_headway == 1.2 and van.accel == pytest.approx(1.8 / 3.5)
    assert config.lane_inflow == pytest.approx(tuple(q / 3600.0 for q in spec.inflow("medium")))
    assert provider.observed is False  # the file's traffic.observe
    obs, _ = env.reset()
    assert env.entities.mask.sum(axis=1).min() > 10
    assert obs.shape == (4, 2, 17)


def test_light_and_heavy_differ_and_none_brings_no_vehicles() -> None:
    counts = {}
    for level in ("none", "light", "heavy"):
        env = lanechange.batched_env("C2-fixed", 16, seed=1, traffic=level)
        env.reset()
        counts[level] = env.entities.mask.sum() / 16 if env.provider.capacity else 0.0
    assert counts["none"] == 0.0
    assert 3 < counts["light"] < 10 < 25 < counts["heavy"] < 40
    # an empty level keeps the largest level's slots: a K that fits heavy fits none
    heavy = lanechange.batched_env("C2", 1, traffic="heavy").provider.capacity
    none = lanechange.batched_env("C2", 1, traffic="none", observe_traffic=True, num_observed_others=heavy)
    assert none.provider.capacity == heavy
    obs, _ = none.reset(seed=0)
    present = obs[0, :, 10:].reshape(2, heavy, 7)[..., 6]
    assert present.sum(axis=1).tolist() == [1.0, 1.0]  # nothing but the other car to see


def test_unknown_level_is_a_named_error_listing_the_levels() -> None:
    with pytest.raises(TrafficConfigError, match=r"unknown traffic level 'rush'.*'traffic'.*\['none', 'light'"):
        lanechange.batched_env("C2", 1, traffic="rush")


def test_seeing_traffic_and_k_larger_than_the_capacity() -> None:
    env = lanechange.batched_env("C2", 8, seed=2, traffic="medium", observe_traffic=True, num_observed_others=6)
    obs, _ = env.reset()
    others = obs[..., 10:].reshape(8, 2, 6, 7)
    assert others[..., 6].sum(axis=-1).min() == 6  # the road is full enough: six present slots
    capacity = env.provider.capacity
    with pytest.raises(ValueError, match=rf"num_observed_others must be in \[0, {capacity + 1}\]"):
        lanechange.batched_env("C2", 1, traffic="medium", observe_traffic=True, num_observed_others=capacity + 2)
    with pytest.raises(ValueError, match=r"observation_radius' = -1"):
        lanechange.batched_env("C2", 1, observation_radius=-1.0)


def test_the_config_chooses_the_lanes_a_learned_car_leads_in() -> None:
    assert shipped_traffic("C2-fixed", 4).options.learned_car_lanes == "centre"  # the file's rule
    default = lanechange.batched_env("C2-fixed", 2, seed=0, traffic="light")
    chosen = make_batched("C2-fixed", 2, seed=0, traffic="light", learned_car_lanes="footprint")
    assert isinstance(default.provider, BatchedTraffic) and isinstance(chosen.provider, BatchedTraffic)
    assert (default.provider.config.learned_car_lanes, chosen.provider.config.learned_car_lanes) == (
        "centre", "footprint")
    with pytest.raises(ValueError, match=r"'LaneChangeConfig.learned_car_lanes' = 'body' must be one of "
                                         r"\['centre', 'footprint'\] or None"):
        lanechange.batched_env("C2-fixed", 1, traffic="light", learned_car_lanes="body")


def test_registry_and_views_build_the_same_traffic() -> None:
    a = make_batched("C2", 4, seed=5, traffic="light", observe_traffic=True, num_observed_others=3)
    b = lanechange.batched_env("C2", 4, seed=5, traffic="light", observe_traffic=True, num_observed_others=3)
    actions = np.random.default_rng(0).uniform(-1, 1, (50, 4, 2, 2))
    for env in (a, b):
        env.reset()
        for step in actions:
            env.step(step)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.entities.state, b.entities.state)
    view = lanechange.parallel_env("C2", traffic="light")
    view.reset(seed=0)
    assert isinstance(view.batched.provider, BatchedTraffic)


def test_without_traffic_nothing_changes() -> None:
    plain = lanechange.batched_env("C2", 32, seed=7)
    explicit = lanechange.batched_env("C2", 32, seed=7, traffic=None, observation_radius=None)
    assert isinstance(plain.provider, NoEntities) and isinstance(explicit.provider, NoEntities)
    actions = np.random.default_rng(1).uniform(-1, 1, (60, 32, 2, 2))
    for env in (plain, explicit):
        env.reset()
        for step in actions:
            out = env.step(step)
    np.testing.assert_array_equal(plain.obs, explicit.obs)
    assert "broken_traffic" not in out[-1]


def test_the_shipped_spec_is_cached_and_follows_the_lane_count() -> None:
    assert shipped_traffic("C2", 4) is shipped_traffic("C2", 4)
    env = lanechange.batched_env("C2", 2, seed=0, traffic="medium", lanes=5)
    assert env.provider.config.lanes == 5
    env.reset()
    assert env.entities.state[..., 1][env.entities.mask].max() < 5.0


def test_a_host_with_its_own_road_users_refuses_the_scenarios_traffic() -> None:
    import gymnasium

    with pytest.raises(ValueError, match=r"brings its own road users \(BatchedTraffic.*entities=RoadVehicles"):
        gymnasium.make("lanechange/C2-v0", config={"traffic": "medium"}).reset(seed=0)


def test_a_solo_world_keeps_the_traffic_layout_with_just_the_slots_it_needs() -> None:
    """Stage 1 of a traffic config: no road users, the K-slot layout, every slot empty, and
    only the K - (N - 1) always-empty entity slots the layout needs (not the traffic's capacity)."""
    config = {"traffic": "medium", "observe_traffic": True, "num_observed_others": 4, "observation_radius": 4.0}
    solo = lanechange.batched_env("C2-fixed", 8, solo=True, seed=3, **config)
    assert isinstance(solo.provider, NoEntities) and solo.provider.capacity == 3
    assert solo.layout.num_others == 4
    obs, _ = solo.reset()
    actions = np.random.default_rng(2).uniform(-1, 1, (40, 8, 2, 2))
    for step in actions:
        obs = solo.step(step)[0]
        assert obs.shape == (8, 2, 10 + 4 * 7)
        assert not obs[..., 10:].any()  # nothing to see: zeros, present = 0
    # K = N - 1 needs no entity slots at all
    one = lanechange.batched_env("C2-fixed", 2, solo=True, **{**config, "num_observed_others": 1})
    assert one.provider.capacity == 0


def test_fixed_agent_slots_show_the_other_car_first_whatever_the_radius() -> None:
    config = {"traffic": "medium", "observe_traffic": True, "num_observed_others": 4, "observation_radius": 1.0}
    fixed = lanechange.batched_env("C2-fixed", 16, seed=4, agent_slots="fixed", **config)
    shared = lanechange.batched_env("C2-fixed", 16, seed=4, **config)
    for env in (fixed, shared):
        env.reset()
    actions = np.random.default_rng(3).uniform(-1, 1, (30, 16, 2, 2))
    for step in actions:
        fixed.step(step)
        shared.step(step)
        both = fixed.active.all(axis=1)
        slot0 = fixed.obs[..., 10:17]
        assert np.all(slot0[both][..., 6] == 1.0)  # the other car, seen while both drive
        true_dx = fixed.state[:, ::-1, 0] - fixed.state[:, :, 0]
        assert np.allclose(slot0[both][..., 0], true_dx[both], atol=0.25)  # within the others noise
    far = np.hypot(*(fixed.state[:, 1, :2] - fixed.state[:, 0, :2]).T) > 1.0
    assert far.any()  # some cars are beyond the radius: shared slots would not show them
