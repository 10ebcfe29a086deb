"""Success per traffic level (``iamarl evaluate --traffic``) and the SUMO overrides of a traffic-trained run."""

from __future__ import annotations

from pathlib import Path

import pytest

from evaluation.traffic_levels import traffic_level_rows, write_traffic_levels
from iamarl.evaluate_cli import traffic_levels_of
from iamarl.sumo_eval_cli import sumo_overrides

# the traffic configs' curriculum is left out: these tests train the run's own level only
TINY = {"traffic_curriculum": [], "curriculum_iterations": [],
        "iterations": 1, "num_envs": 2, "rollout_steps": 8, "hidden": [8], "tensorboard": False,
        "critic_thread": False}


@pytest.fixture(scope="module")
def traffic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from trainers.api import traffic_config_file, train

    root = tmp_path_factory.mktemp("runs")
    return train("C2-fixed", "matrpo", 0, root / "C2-fixed-traffic-matrpo-s0", TINY, progress=False,
                 config_file=traffic_config_file("C2-fixed", "matrpo"))


def test_every_run_is_played_at_every_level_with_collisions_by_kind(traffic_run: Path, tmp_path: Path) -> None:
    from trainers.policy import load_run

    run = load_run(traffic_run)
    levels, densities = traffic_levels_of("C2-fixed", "none,heavy")
    assert levels == ["none", "heavy"] and densities["none"] == 0.0 and densities["heavy"] > 0
    rows = traffic_level_rows([run], levels, episodes=8, seed=0)
    assert [row["level"] for row in rows] == levels
    assert rows[0]["collision_traffic"] == 0.0  # no traffic, no traffic collisions
    for row in rows:
        kinds = (row["collision_road"], row["collision_traffic"], row["collision_car"])
        assert max(kinds) <= row["collision_any"] <= min(1.0, sum(kinds))
        assert row["success"] + row["collision_any"] <= 1.0 + 1e-9
    again = traffic_level_rows([run], levels, episodes=8, seed=0)
    assert again == rows  # seeded: the same episodes
    paths = write_traffic_levels(rows, levels, densities, tmp_path)
    assert all(p.is_file() for p in paths.values())
    assert "heavy success (%)" in paths["markdown"].read_text()


def test_unknown_levels_and_envs_without_traffic_are_named_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown level\(s\) \['rush'\]"):
        traffic_levels_of("C2", "light,rush")
    with pytest.raises(ValueError, match="has no traffic levels"):
        traffic_levels_of("R2", "all")


def test_sumo_gets_the_observation_a_run_was_trained_with() -> None:
    config = {"traffic": "medium", "observe_traffic": True, "traffic_capacity": 30, "num_observed_others": 4,
              "observation_radius": 4.0, "solo_goals": "own"}
    assert sumo_overrides(config) == {"traffic": {"observe": True}, "num_observed_others": 4,
                                      "observation_radius": 4.0, "solo_goals": "own"}
    assert sumo_overrides({"max_steps": 300}) == {"max_steps": 300}  # empty-road runs: unchanged
    # the batched traffic's rule for the lanes a car leads in: SUMO's lane model decides there
    assert sumo_overrides({**config, "learned_car_lanes": "footprint"}) == sumo_overrides(config)


def test_a_scenario_whose_road_differs_from_the_runs_is_named() -> None:
    import lanechange
    from iamarl.sumo_eval_cli import scenario_mismatches

    trained = lanechange.make_scenario("C2-fixed").config
    assert scenario_mismatches(trained, trained) == []
    wider = lanechange.make_scenario("C2-fixed", lanes=5, observation_radius=3.0).config
    assert scenario_mismatches(trained, wider) == ["lanes: trained 4, scenario 5",
                                                   "observation_radius: trained None, scenario 3.0"]


def test_sumo_rows_sit_beside_the_batched_ones_with_the_gap(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from evaluation.traffic_levels import summary_table, sumo_level_rows

    def run(traffic: str | None, seed: int) -> SimpleNamespace:
        config = {"traffic": traffic} if traffic else {}
        return SimpleNamespace(run_dir=Path(f"r{seed}"), env_name="C2-fixed", algo="iatrpo", seed=seed,
                               env_config=config)

    def result(level: str, success: float) -> SimpleNamespace:
        return SimpleNamespace(level=level, episodes=10, success=success, collision_any=0.5 * (1 - success),
                               collision_course=0.0, collision_traffic=0.5 * (1 - success), collision_agent=0.0)

    batched = [{"run": "r0", "env": "C2-fixed", "algo": "iatrpo", "seed": 0, "trained": "medium", "world": "batched",
                "level": "light", "episodes": 10, "success": 0.9, "collision_any": 0.1, "collision_road": 0.0,
                "collision_traffic": 0.1, "collision_car": 0.0, "timeout": 0.0}]
    sumo = sumo_level_rows(run("medium", 0), [result("light", 0.6)])
    sumo += sumo_level_rows(run(None, 1), [result("light", 0.2)])
    assert [r["trained"] for r in sumo] == ["medium", "empty road"] and sumo[0]["world"] == "sumo"
    assert sumo[0]["timeout"] == pytest.approx(0.2)  # neither success nor collision
    # counted in episodes: 1 - 0.94 - 0.06 is 5.6e-17 in floats, no episode timed out
    exact = SimpleNamespace(level="light", episodes=200, success=0.94, collision_any=0.06, collision_course=0.0,
                            collision_traffic=0.0, collision_agent=0.06)
    assert sumo_level_rows(run("medium", 0), [exact])[0]["timeout"] == 0.0
    table = "\n".join(summary_table(batched + sumo, ["light"]))
    assert "| C2-fixed | iatrpo | medium | gap (batched - SUMO, points) | +30.0 |" in table
    assert "| C2-fixed | iatrpo | empty road | sumo | 20.0 ± 0.0 (1) |" in table
    assert table.count("gap") == 1  # the empty-road policy has no batched rows here
    paths = write_traffic_levels(batched + sumo, ["light"], {"light": 12.0}, tmp_path)
    assert paths["figure"].stat().st_size > 0 and "sumo" in paths["csv"].read_text()


def test_rows_name_a_run_by_its_label_so_teacher_runs_stand_apart() -> None:
    from types import SimpleNamespace

    from evaluation.traffic_levels import summary_table, sumo_level_rows

    result = SimpleNamespace(level="light", episodes=10, success=0.5, collision_any=0.5, collision_course=0.0,
                             collision_traffic=0.5, collision_agent=0.0)
    plain = SimpleNamespace(run_dir=Path("a"), env_name="C2", algo="iatrpo", seed=0, env_config={"traffic": "medium"})
    teacher = SimpleNamespace(**{**vars(plain), "run_dir": Path("b"), "label": "iatrpo+teacher"})
    rows = sumo_level_rows(plain, [result]) + sumo_level_rows(teacher, [result])
    assert [row["algo"] for row in rows] == ["iatrpo", "iatrpo+teacher"]
    table = "\n".join(summary_table(rows, ["light"]))
    assert "| C2 | iatrpo | medium | sumo |" in table and "| C2 | iatrpo+teacher | medium | sumo |" in table


def test_sumo_without_traffic_levels_is_a_named_error(tmp_path: Path) -> None:
    from iamarl.cli import main

    assert main(["evaluate", str(tmp_path), "--sumo"]) == 2
