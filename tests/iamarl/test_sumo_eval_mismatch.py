"""Mismatch checks of ``iamarl sumo-eval`` (and ``iamarl evaluate --sumo``, which shares
:func:`iamarl.sumo_eval_cli.run_scenario`): a scenario with another lane count, road length,
number of cars or observation layout than the run is a named error, or with
``--allow-scenario-mismatch`` a warning naming the difference; another number of cars or
observation size stays an error. The issue's five-lane example is reproduced as it was
reported (``--scenario five_lane.toml`` on a four-lane run)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import lanechange
from iamarl import sumo_eval_cli as sumo_cli
from iamarl.cli import main
from iamarl.sumo_eval_cli import run_scenario, scenario_mismatches, stated_fields
from lanechange.scenario import SCENARIO_DIR
from sumo_scenarios.scenario_file import read_scenario_table


class Steady:
    """Drives straight ahead slowly (enough to run an episode; not a learned policy)."""

    def __init__(self, obs_dim: int = 17) -> None:
        self.obs_dim, self.calls = obs_dim, 0

    def act(self, obs: np.ndarray, *, deterministic: bool = True) -> np.ndarray:
        assert obs.shape[1] == self.obs_dim
        self.calls += 1
        return np.tile([0.2, 0.0], (len(obs), 1))


def fake_run(env_name: str = "C2-fixed", env_config: dict[str, Any] | None = None, cars: int = 2) -> Any:
    return SimpleNamespace(env_name=env_name, env_config=env_config or {}, algo="steady", seed=0,
                           policies=[Steady(10 + 7 * (cars - 1)) for _ in range(cars)])


def scenario_file(tmp_path: Path, name: str, edits: dict[str, str], base: str = "C2-fixed") -> Path:
    """A copy of a shipped scenario file with whole lines replaced (``old line start -> new line``)."""
    text = (SCENARIO_DIR / f"{base}.toml").read_text()
    for old, new in edits.items():
        text, count = re.subn(rf"^{re.escape(old)}.*$", new, text, flags=re.MULTILINE)
        assert count == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(f'name = "{base}"', f'name = "{name}"'))
    return path


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A network cache for this module's SUMO runs (not ~/.cache)."""
    return tmp_path_factory.mktemp("sumo-cache")


@pytest.fixture
def five_lane(tmp_path: Path) -> Path:
    return scenario_file(tmp_path, "five_lane", {"lanes = ": "lanes = 5"})


@pytest.mark.parametrize("env_config", [{}, {"lanes": 4}, {"lanes": 4, "max_steps": 30}])
def test_the_five_lane_example_of_the_issue_is_refused(
    env_config: dict[str, Any], five_lane: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``iamarl sumo-eval RUN --scenario five_lane.toml`` with a four-lane run: before, the
    run's config could make the file's road four lanes without a word; now a named error."""
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: fake_run(env_config=env_config))
    code = main(["sumo-eval", str(tmp_path / "run"), "--scenario", str(five_lane), "--traffic", "none",
                 "--episodes", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert "scenario 'five_lane' differs from the road and cars run" in err
    assert "lanes: trained 4, scenario 5" in err and "--allow-scenario-mismatch" in err
    assert not (tmp_path / "run" / "sumo_eval").exists()


def test_allowed_five_lane_mismatch_warns_and_drives_the_files_road(
    five_lane: Path, tmp_path: Path, cache_dir: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    run = fake_run(env_config={"lanes": 4, "max_steps": 5})
    monkeypatch.setattr(sumo_cli, "_load_run", lambda path: run)
    out = tmp_path / "eval"
    code = main(["sumo-eval", str(tmp_path / "run"), "--scenario", str(five_lane), "--traffic", "none",
                 "--episodes", "1", "--no-progress", "--no-baseline", "--allow-scenario-mismatch",
                 "--out", str(out), "--cache-dir", str(cache_dir)])
    err = capsys.readouterr().err
    assert code == 0
    assert "warning: scenario 'five_lane' differs" in err and "lanes: trained 4, scenario 5" in err
    assert json.loads((out / "sumo_eval.json").read_text())["scenario"] == "five_lane"
    assert run.policies[0].calls > 0
    # the file's five lanes, with the run's (unmatched) max_steps
    scenario = run_scenario(run, "run", str(five_lane), allow_mismatch=True)
    assert scenario.lane_change.lanes == 5 and scenario.lane_change.max_steps == 5
    capsys.readouterr()


def test_road_length_difference_is_named(tmp_path: Path) -> None:
    longer = scenario_file(tmp_path, "longer", {"length = 12.0": "length = 14.0"})
    with pytest.raises(ValueError, match=r"road_length: trained 12.0, scenario 14.0"):
        run_scenario(fake_run(), "run", str(longer))


def test_another_number_of_cars_is_an_error_even_when_allowed(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"agents: trained 2 \['bottom', 'top'\], scenario 4 \['bottom', 'lower', "
                       r"'upper', 'top'\].*cannot drive these cars: 2 cars trained, 4 in the scenario; "
                       r"num_observed_others \(K\): trained 1, scenario 3, which --allow-scenario-mismatch"):
        run_scenario(fake_run(), "run", "C4", allow_mismatch=True)
    with pytest.raises(ValueError, match=r"agents: trained 3 .*scenario 2 .*3 cars trained, 2 in the scenario"):
        run_scenario(fake_run("C3", cars=3), "run", "C2-fixed", allow_mismatch=True)
    assert "warning" not in capsys.readouterr().err


def test_c3_and_c4_runs_get_their_own_shipped_scenarios() -> None:
    for variant, cars in (("C3", 3), ("C4", 4)):
        scenario = run_scenario(fake_run(variant, cars=cars), "run")
        assert scenario.name == variant and len(scenario.lane_change.agent_names) == cars


def test_observation_layout_differences_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seeing = scenario_file(tmp_path, "seeing", {"observe = ": "observe = true"})
    with pytest.raises(ValueError, match=r"traffic.observe: trained False, scenario True"):
        run_scenario(fake_run(), "run", str(seeing))
    # the run saw traffic (K = 3), the file states the cars do not: named, allowed with a warning
    trained = {"observe_traffic": True, "num_observed_others": 3, "traffic": "medium"}
    with pytest.raises(ValueError, match=r"traffic.observe: trained True, scenario False"):
        run_scenario(fake_run(env_config=trained, cars=2), "run", "C2-fixed")
    # the run's own scenario takes the run's observation
    own = run_scenario(fake_run(env_config=trained), "run")
    assert own.traffic.observe and own.lane_change.num_observed_others == 3
    k_two = scenario_file(tmp_path, "k_two", {"max_steps = ": "max_steps = 200\nnum_observed_others = 2"})
    with pytest.raises(ValueError, match=r"num_observed_others \(K\): trained 1, scenario 2.*does not allow"):
        run_scenario(fake_run(), "run", str(k_two), allow_mismatch=True)
    slots = scenario_file(tmp_path, "slots", {"max_steps = ": 'max_steps = 200\nagent_slots = "fixed"'})
    run_scenario(fake_run(), "run", str(slots), allow_mismatch=True)
    assert "agent_slots: trained 'shared', scenario 'fixed'" in capsys.readouterr().err


def test_mismatch_helpers() -> None:
    c2 = lanechange.make_scenario("C2-fixed").config
    c4 = lanechange.make_scenario("C4").config
    assert scenario_mismatches(c4, c4) == []
    named = [d.split(":")[0] for d in scenario_mismatches(c2, c4)]
    assert named == ["variant", "agents", "cars", "num_observed_others (K)"]
    table = read_scenario_table("C2")[0]
    assert {"lanes", "lane_width", "road_length", "variant", "observe_traffic"} <= stated_fields(table)
    assert stated_fields({"road": {"lanes": 5}}) == {"lanes"}
