"""Both backends: seeding across processes, cleanup, the libsumo guard, clear errors."""

from __future__ import annotations

import gc
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_seed_test

import sumo_scenarios
from sumo_scenarios import SumoError, SumoNotAvailableError
from sumo_scenarios.backend import Simulation, libsumo_loaded, sumo_args
from sumo_scenarios.network import ensure_network


def drive(env: object, steps: int) -> np.ndarray:
    """Cars and sorted traffic positions over ``steps`` cruising steps."""
    rows = []
    for _ in range(steps):
        if not env.agents:  # type: ignore[attr-defined]
            break
        env.step({a: np.array([0.4, 0.1]) for a in env.agents})  # type: ignore[attr-defined]
        traffic = env.traffic.state  # type: ignore[attr-defined]
        order = np.lexsort((traffic[:, 1], traffic[:, 0]))
        rows.append(np.concatenate([env.cars.ravel(), traffic[order].ravel()]))  # type: ignore[attr-defined]
    return np.concatenate(rows)


def test_pettingzoo_seed_test_with_traffic_over_traci(cache_dir: Path, sumo_children: Callable[[], list[int]]) -> None:
    """Two envs at once need two simulations: TraCI servers (libsumo has one per process)."""
    parallel_seed_test(lambda: sumo_scenarios.parallel_env("C2", "medium", "traci", cache_dir=str(cache_dir)))
    assert sumo_children() == []


def test_libsumo_and_traci_simulate_the_same_traffic(cache_dir: Path) -> None:
    runs = []
    for backend in ("libsumo", "traci"):
        env = sumo_scenarios.parallel_env("C2-fixed", "heavy", backend, cache_dir=str(cache_dir))
        env.reset(seed=8)
        runs.append(drive(env, 60))
        env.close()
    assert runs[0].shape == runs[1].shape
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)


def test_close_leaves_no_process_and_no_libsumo_state(cache_dir: Path, sumo_children: Callable[[], list[int]]) -> None:
    env = sumo_scenarios.parallel_env("C2", "light", "traci", cache_dir=str(cache_dir))
    assert sumo_children() == []  # nothing starts before the first reset
    for seed in range(3):
        env.reset(seed=seed)
        assert len(sumo_children()) == 1, "reset reloads the same server"
    process = env.simulation.process
    env.close()
    assert process is not None and process.poll() is not None
    assert sumo_children() == []
    env.close()  # closing twice is fine

    env = sumo_scenarios.parallel_env("C2", "light", "libsumo", cache_dir=str(cache_dir))
    env.reset(seed=0)
    assert libsumo_loaded()
    env.close()
    assert not libsumo_loaded()
    env.reset(seed=1)  # a closed env starts again
    assert libsumo_loaded() and env.traffic.count > 0
    env.close()
    assert not libsumo_loaded()


def test_an_unclosed_traci_env_ends_its_server_when_collected(
    cache_dir: Path, sumo_children: Callable[[], list[int]]
) -> None:
    env = sumo_scenarios.parallel_env("C2", "none", "traci", cache_dir=str(cache_dir))
    env.reset(seed=0)
    process = env.simulation.process
    del env
    gc.collect()
    assert process is not None and process.poll() is not None
    assert sumo_children() == []


def test_one_libsumo_simulation_per_process(cache_dir: Path) -> None:
    first = sumo_scenarios.parallel_env("C2", "none", cache_dir=str(cache_dir))
    second = sumo_scenarios.parallel_env("C2", "none", cache_dir=str(cache_dir))
    first.reset(seed=0)
    with pytest.raises(SumoError, match=r"one simulation per process.*backend='traci'"):
        second.reset(seed=0)
    first.step({a: np.zeros(2) for a in first.agents})  # the first is unharmed
    first.close()
    second.reset(seed=0)
    del second  # an env dropped without close() frees libsumo too
    gc.collect()
    assert not libsumo_loaded()
    third = sumo_scenarios.parallel_env("C2", "light", cache_dir=str(cache_dir))
    third.reset(seed=0)
    assert third.traffic.count > 0
    third.close()


def test_sumo_errors_are_clear_and_leave_nothing_behind(
    tmp_path: Path, cache_dir: Path, sumo_children: Callable[[], list[int]]
) -> None:
    sf = sumo_scenarios.load_scenario("C2")
    files = ensure_network(sf, cache_dir)
    missing = tmp_path / "missing.net.xml"
    for backend in ("libsumo", "traci"):
        sim = Simulation(backend)
        args = sumo_args(missing, files.routes_for("none"), step_length=0.1, seed=0)
        with pytest.raises(SumoError, match=r"missing\.net\.xml"):
            sim.start_or_load(args)
        sim.close()
    assert not libsumo_loaded() and sumo_children() == []

    sim = Simulation("libsumo")
    sim.start_or_load(sumo_args(files.net, files.routes_for("none"), step_length=0.1, seed=0))
    with (
        pytest.raises(SumoError, match=r"SUMO error while moving: Vehicle 'nobody' is not known"),
        sim.errors("moving"),
    ):
        sim.api.vehicle.moveToXY("nobody", "", -1, 0.0, 0.0, 90.0, keepRoute=2)
    sim.close()
    assert not libsumo_loaded()


def test_bad_arguments(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("IAMARL_SUMO_CACHE", str(tmp_path / "cache"))
    with pytest.raises(ValueError, match=r"backend must be one of \['libsumo', 'traci'\]"):
        sumo_scenarios.parallel_env("C2", "none", backend="sumo")
    with pytest.raises(ValueError, match="gui=True needs backend='traci'"):
        sumo_scenarios.parallel_env("C2", "none", gui=True)
    with pytest.raises(ValueError, match="render_mode must be None"):
        sumo_scenarios.parallel_env("C2", "none", render_mode="human")
    with pytest.raises(ValueError, match="unknown traffic level 'rush'"):
        sumo_scenarios.parallel_env("C2", "rush")
    with pytest.raises(
        sumo_scenarios.ScenarioFileError,
        match=r"bogus: unknown key; allowed: scenario tables .* and lane-change fields",
    ):
        sumo_scenarios.parallel_env("C2", "none", bogus=1)
    assert not (tmp_path / "cache").exists(), "bad arguments are rejected before any network is generated"


def test_missing_sumo_is_a_clear_error_not_an_import_crash(monkeypatch: pytest.MonkeyPatch, cache_dir: Path) -> None:
    monkeypatch.setitem(sys.modules, "libsumo", None)  # import libsumo now raises ImportError
    env = sumo_scenarios.parallel_env("C2", "none", cache_dir=str(cache_dir))
    with pytest.raises(SumoNotAvailableError, match=r"pip install 'iamarl\[sumo\]'"):
        env.reset(seed=0)
    # a fresh interpreter without libsumo and traci imports the package and builds envs
    code = (
        "import sys; sys.modules['libsumo'] = None; sys.modules['traci'] = None\n"
        "import sumo_scenarios\n"
        f"env = sumo_scenarios.parallel_env('C2', 'none', cache_dir={str(cache_dir)!r})\n"
        "try:\n    env.reset()\nexcept sumo_scenarios.SumoNotAvailableError as e:\n    print('clear:', e)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert "clear: the SUMO backend 'libsumo' cannot be imported" in result.stdout


def test_gui_runs_sumo_gui_over_traci(cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No display here: check the command, with the server launch replaced."""
    launched: list[list[str]] = []

    def fake_popen(command: list[str], **kwargs: object) -> None:
        launched.append(command)
        raise OSError("no display in the test")

    env = sumo_scenarios.parallel_env("C2", "light", "traci", gui=True, cache_dir=str(cache_dir))
    monkeypatch.setattr(subprocess, "Popen", fake_popen)
    with pytest.raises(SumoError, match=r"cannot run the SUMO binary .*sumo-gui: no display"):
        env.reset(seed=0)
    (command,) = launched
    assert Path(command[0]).name == "sumo-gui"
    for flag in ("--start", "--quit-on-end", "--remote-port"):
        assert flag in command
    assert command[command.index("--delay") + 1] == "100"  # real time: one 0.1 s step per 100 ms
    env.close()
