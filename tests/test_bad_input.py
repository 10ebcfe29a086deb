"""The bad-input battery: over a hundred wrong inputs across the command line, config files,
the envs (Gymnasium, PettingZoo, batched), scenario files and run folders.

Every case must end in a *named* error: on the command line an ``iamarl <command>: error:``
line (or argparse's usage error) with exit code 2 and no traceback; in Python an exception of
the documented class whose message names the field, file or argument. A case that is accepted
silently, or that fails with a traceback or an unrelated exception, fails the test.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from simcore.config import ConfigError

# ---------------------------------------------------------------------------- shared run folders
TINY = {"iterations": 1, "num_envs": 2, "rollout_steps": 4, "hidden": [8], "tensorboard": False,
        "critic_thread": False}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Finished tiny runs (R2, R3, C2-fixed), an unfinished one, and broken copies."""
    from trainers.api import train

    root = tmp_path_factory.mktemp("runs")
    made = {name: train(env, "matrpo", 0, root / name, TINY, progress=False)
            for name, env in (("R2", "R2"), ("R3", "R3"), ("C2-fixed", "C2-fixed"))}
    made["unfinished"] = train("R2", "matrpo", 0, root / "unfinished", {**TINY, "iterations": 3}, progress=False,
                               stop_after=1)
    mixed = root / "R3-with-R2-model"  # an R3 folder whose final model is the R2 run's
    shutil.copytree(made["R3"], mixed)
    shutil.copy(made["R2"] / "final" / "model.pt", mixed / "final" / "model.pt")
    made["R3-with-R2-model"] = mixed
    garbage_model = root / "garbage-model"
    shutil.copytree(made["R2"], garbage_model)
    (garbage_model / "final" / "model.pt").write_bytes(b"\x00\x01 not a torch file")
    made["garbage-model"] = garbage_model
    garbage_config = root / "garbage-config"
    shutil.copytree(made["R2"], garbage_config)
    (garbage_config / "config.toml").write_text("this is = = not toml [")
    made["garbage-config"] = garbage_config
    unknown_key = root / "unknown-key-config"
    shutil.copytree(made["R2"], unknown_key)
    with (unknown_key / "config.toml").open("a") as f:
        f.write("\nwarp_speed = 9\n")
    made["unknown-key-config"] = unknown_key
    return made


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Bad config and scenario files."""
    root = tmp_path_factory.mktemp("files")
    contents: dict[str, str | bytes] = {
        "malformed.toml": "max_kl = = 3\n[trpo\n",
        "binary.toml": b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe",
        "unknown-key.toml": "[trpo]\nmax_kll = 0.01\n",
        "wrong-type.toml": '[trpo]\nmax_kl = "small"\n',
        "wrong-section.toml": "[model]\nmax_kl = 0.01\n",
        "env-mismatch.toml": '[env]\nname = "R3"\n',
        "inf.toml": "[trpo]\nmax_kl = inf\n",
        "scenario-unknown-key.toml": "format = 1\n[road]\nlanes = 4\nbanking = 3\n",
        "scenario-negative-density.toml": "format = 1\n[traffic.levels.medium]\ndensity = -5.0\n",
        "scenario-format-99.toml": "format = 99\n",
        "scenario-few-lanes.toml": "format = 1\n[road]\nlanes = 1\n",
        "scenario-bad-share.toml": 'format = 1\n[[traffic.vehicle_types]]\nid = "car"\nshare = -1.0\n',
        "scenario-bad-default.toml": 'format = 1\nname = "x"\n[traffic]\ndefault = "rush"\n[traffic.levels.none]\n'
                                     "density = 0.0\n",
        "scenario-wrong-type.toml": 'format = 1\n[road]\nlength = "long"\n',
        "scenario-nan.toml": "format = 1\n[road]\nlength = nan\n",
    }
    shipped = (Path(__file__).resolve().parents[1] / "lanechange" / "scenarios" / "C2-fixed.toml").read_text()
    contents["scenario-five-lane.toml"] = shipped.replace("\nlanes = 4", "\nlanes = 5").replace(
        'name = "C2-fixed"', 'name = "five_lane"')
    for name, content in contents.items():
        path = root / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    (root / "a-directory.toml").mkdir()
    return {name: root / name for name in [*contents, "a-directory.toml"]}


# ---------------------------------------------------------------------------- the command line
def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from iamarl.cli import main

    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own usage errors
        code = int(stop.code) if isinstance(stop.code, int) else 2
    return code, capsys.readouterr().err


TRAIN = ["train", "--env", "R2", "--algo", "matrpo", "--no-progress"]

# (case id, argv with {run:NAME}, {file:NAME} and {tmp} placeholders, what stderr must say)
CLI_CASES: list[tuple[str, list[str], str]] = [
    ("train-unknown-env", ["train", "--env", "R9", "--algo", "matrpo"], "invalid choice: 'R9'"),
    ("train-unknown-algo", ["train", "--env", "R2", "--algo", "ppo"], "invalid choice: 'ppo'"),
    ("train-no-env", ["train", "--algo", "matrpo"], "--env and --algo are required"),
    ("train-no-algo", ["train", "--env", "R2"], "--env and --algo are required"),
    ("train-unknown-field", [*TRAIN, "--set", "warp=9"], "warp"),
    ("train-unknown-section-field", [*TRAIN, "--set", "trpo.warp=9"], "warp"),
    ("train-field-in-wrong-section", [*TRAIN, "--set", "model.max_kl=0.1"], "max_kl"),
    ("train-max-kl-inf", [*TRAIN, "--set", "max_kl=inf"], "max_kl"),
    ("train-max-kl-nan", [*TRAIN, "--set", "max_kl=nan"], "max_kl"),
    ("train-max-kl-negative", [*TRAIN, "--set", "max_kl=-0.1"], "max_kl"),
    ("train-max-kl-zero", [*TRAIN, "--set", "max_kl=0"], "max_kl"),
    ("train-max-kl-text", [*TRAIN, "--set", "max_kl=small"], "max_kl"),
    ("train-cg-damping-negative", [*TRAIN, "--set", "cg_damping=-1"], "cg_damping"),
    ("train-vf-stepsize-inf", [*TRAIN, "--set", "vf_stepsize=inf"], "vf_stepsize"),
    ("train-gamma-above-one", [*TRAIN, "--set", "gamma=1.5"], "gamma"),
    ("train-lam-negative", [*TRAIN, "--set", "lam=-0.5"], "lam"),
    ("train-iterations-negative", [*TRAIN, "--set", "iterations=-1"], "iterations"),
    ("train-iterations-fraction", [*TRAIN, "--set", "iterations=1.5"], "iterations"),
    ("train-num-envs-zero", [*TRAIN, "--set", "num_envs=0"], "num_envs"),
    ("train-rollout-steps-zero", [*TRAIN, "--set", "rollout_steps=0"], "rollout_steps"),
    ("train-hidden-zero-width", [*TRAIN, "--set", "hidden=[0]"], "hidden"),
    ("train-critic-thread-text", [*TRAIN, "--set", "critic_thread=maybe"], "critic_thread"),
    ("train-override-without-equals", [*TRAIN, "--set", "max_kl"], "key=value"),
    ("train-override-empty-key", [*TRAIN, "--set", "=3"], "dotted name"),
    ("train-override-dangling-dot", [*TRAIN, "--set", "trpo.=3"], "dotted name"),
    ("train-env-config-unknown", [*TRAIN, "--set", "env_config.warp=1"], "warp"),
    ("train-env-config-out-of-range", [*TRAIN, "--set", "env_config.max_steps=-5"], "max_steps"),
    ("train-env-config-wrong-type", [*TRAIN, "--set", "env_config.max_steps=long"], "max_steps"),
    ("train-seed-negative", [*TRAIN, "--seed", "-1"], "seed"),
    ("train-seed-text", [*TRAIN, "--seed", "one"], "invalid int value"),
    ("train-threads-zero", [*TRAIN, "--threads", "0"], "threads"),
    ("train-threads-too-many", [*TRAIN, "--threads", "1000"], "threads"),
    ("train-config-missing", [*TRAIN, "--config", "{tmp}/nope.toml"], "nope.toml"),
    ("train-config-directory", [*TRAIN, "--config", "{file:a-directory.toml}"], "is a directory"),
    ("train-config-malformed", [*TRAIN, "--config", "{file:malformed.toml}"], "malformed.toml"),
    ("train-config-binary", [*TRAIN, "--config", "{file:binary.toml}"], "binary.toml"),
    ("train-config-unknown-key", [*TRAIN, "--config", "{file:unknown-key.toml}"], "max_kll"),
    ("train-config-wrong-type", [*TRAIN, "--config", "{file:wrong-type.toml}"], "max_kl"),
    ("train-config-wrong-section", [*TRAIN, "--config", "{file:wrong-section.toml}"], "max_kl"),
    ("train-config-env-mismatch", [*TRAIN, "--config", "{file:env-mismatch.toml}"], "sets env = 'R3'"),
    ("train-config-inf", [*TRAIN, "--config", "{file:inf.toml}"], "max_kl"),
    ("train-resume-no-run-dir", ["train", "--resume"], "--resume needs --run-dir"),
    ("train-resume-missing-folder", ["train", "--resume", "--run-dir", "{tmp}/nowhere"], "nothing to resume"),
    ("train-resume-env-mismatch", ["train", "--resume", "--run-dir", "{run:unfinished}", "--env", "R3"],
     "does not match the run folder's env"),
    ("train-resume-seed-mismatch", ["train", "--resume", "--run-dir", "{run:unfinished}", "--seed", "4"],
     "does not match the run folder's seed"),
    ("train-resume-change-max-kl", ["train", "--resume", "--run-dir", "{run:unfinished}", "--set", "max_kl=0.5"],
     "cannot change"),
    ("train-resume-garbage-config", ["train", "--resume", "--run-dir", "{run:garbage-config}"], "config.toml"),
    ("train-resume-unknown-key-config", ["train", "--resume", "--run-dir", "{run:unknown-key-config}"],
     "warp_speed"),
    ("train-unfinished-without-resume", [*TRAIN, "--run-dir", "{run:unfinished}"], "pass --resume"),
    ("train-other-run-in-folder", ["train", "--env", "R3", "--algo", "matrpo", "--run-dir", "{run:R2}"],
     "holds env=R2"),
    ("evaluate-missing", ["evaluate", "{tmp}/nowhere", "--out", "{tmp}/e1"], "nowhere"),
    ("evaluate-not-a-run", ["evaluate", "{tmp}", "--out", "{tmp}/e2"], "run"),
    ("evaluate-unfinished", ["evaluate", "{run:unfinished}", "--out", "{tmp}/e3"], "unfinished"),
    ("evaluate-episodes-zero", ["evaluate", "{run:R2}", "--episodes", "0"], "positive integer"),
    ("evaluate-sumo-without-traffic", ["evaluate", "{run:C2-fixed}", "--sumo", "--out", "{tmp}/e4"], "--traffic"),
    ("evaluate-episodes-negative", ["evaluate", "{run:R2}", "--episodes", "-3"], "positive integer"),
    ("evaluate-episodes-text", ["evaluate", "{run:R2}", "--episodes", "many"], "positive integer"),
    ("evaluate-threads-zero", ["evaluate", "{run:R2}", "--threads", "0"], "positive integer"),
    ("evaluate-jobs-zero", ["evaluate", "{run:R2}", "--jobs", "0"], "positive integer"),
    ("evaluate-mixed-teams-zero", ["evaluate", "{run:R2}", "--mixed-teams", "0"], "positive integer"),
    ("evaluate-bad-sa-world", ["evaluate", "{run:R2}", "--sa-world", "alone"], "invalid choice"),
    ("evaluate-r3-folder-with-r2-model", ["evaluate", "{run:R3-with-R2-model}", "--out", "{tmp}/e4"], "R3"),
    ("evaluate-garbage-model", ["evaluate", "{run:garbage-model}", "--out", "{tmp}/e5"], "model.pt"),
    ("evaluate-garbage-config", ["evaluate", "{run:garbage-config}", "--out", "{tmp}/e6"], "config.toml"),
    ("reproduce-jobs-zero", ["reproduce", "--jobs", "0"], "positive integer"),
    ("reproduce-seeds-zero", ["reproduce", "--seeds", "0"], "positive integer"),
    ("reproduce-unknown-env", ["reproduce", "--envs", "R9"], "invalid choice"),
    ("reproduce-unknown-algo", ["reproduce", "--algos", "ppo"], "invalid choice"),
    ("reproduce-bad-override", ["reproduce", "--out", "{tmp}/r1", "--set", "max_kl=inf"], "max_kl"),
    ("reproduce-unknown-override", ["reproduce", "--out", "{tmp}/r2", "--set", "warp=1"], "warp"),
    ("sumo-eval-missing-run", ["sumo-eval", "{tmp}/nowhere"], "nowhere"),
    ("sumo-eval-unfinished-run", ["sumo-eval", "{run:unfinished}"], "incomplete"),
    ("sumo-eval-robot-run", ["sumo-eval", "{run:R2}"], "R2"),
    ("sumo-eval-unknown-level", ["sumo-eval", "{run:C2-fixed}", "--traffic", "rush"], "rush"),
    ("sumo-eval-unknown-film-level", ["sumo-eval", "{run:C2-fixed}", "--film", "rush"], "rush"),
    ("sumo-eval-missing-scenario", ["sumo-eval", "{run:C2-fixed}", "--scenario", "{tmp}/nope.toml"], "nope.toml"),
    ("sumo-eval-bad-scenario", ["sumo-eval", "{run:C2-fixed}", "--scenario", "{file:scenario-unknown-key.toml}"],
     "banking"),
    ("sumo-eval-other-road", ["sumo-eval", "{run:C2-fixed}", "--scenario", "{file:scenario-five-lane.toml}"],
     "lanes: trained 4, scenario 5"),
    ("sumo-eval-episodes-zero", ["sumo-eval", "{run:C2-fixed}", "--episodes", "0"], "episodes"),
    ("sumo-eval-bad-backend", ["sumo-eval", "{run:C2-fixed}", "--backend", "carla"], "invalid choice"),
    ("sumo-eval-negative-ttc", ["sumo-eval", "{run:C2-fixed}", "--ttc-threshold", "-1", "--episodes", "1"], "ttc"),
    ("sumo-net-missing-scenario", ["sumo-net", "{tmp}/nope.toml"], "nope.toml"),
    ("sumo-net-binary-scenario", ["sumo-net", "{file:binary.toml}"], "binary.toml"),
    ("sumo-net-format-99", ["sumo-net", "{file:scenario-format-99.toml}"], "format"),
    ("unknown-command", ["fly"], "invalid choice: 'fly'"),
]


def _fill(argv: list[str], runs: dict[str, Path], files: dict[str, Path], tmp: Path) -> list[str]:
    out = []
    for arg in argv:
        for name, path in runs.items():
            arg = arg.replace(f"{{run:{name}}}", str(path))
        for name, path in files.items():
            arg = arg.replace(f"{{file:{name}}}", str(path))
        out.append(arg.replace("{tmp}", str(tmp)))
    return out


@pytest.mark.parametrize(("argv", "says"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_the_command_line_names_the_problem_without_a_traceback(
    argv: list[str], says: str, runs: dict[str, Path], files: dict[str, Path], tmp_path: Path,
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)  # a default run folder (runs/...) would land here, never in the repo
    def snapshot() -> dict[Path, int]:  # the finished run's files (its .lock is taken and released: not content)
        return {p: p.stat().st_mtime_ns for p in Path(runs["R2"]).rglob("*") if p.is_file() and p.name != ".lock"}

    before = snapshot()
    code, err = cli(_fill(argv, runs, files, tmp_path), capsys)
    assert code == 2, err
    assert "error:" in err and "Traceback" not in err
    assert says.lower() in err.lower(), err
    assert snapshot() == before
    assert not (tmp_path / "runs").exists()  # nothing was trained by a refused command


# ---------------------------------------------------------------------------- config values, field by field
def _bad_values() -> list[tuple[str, Any]]:
    """For every bounded numeric field of TrainConfig: a value below its range, NaN for floats, a string."""
    from trainers.config import TrainConfig

    cases: list[tuple[str, Any]] = []
    for f in dataclasses.fields(TrainConfig):
        meta = f.metadata
        if "range" not in meta or meta["range"][0] is None or f.name == "hidden":
            continue
        low = meta["range"][0]
        is_float = isinstance(f.default, float)
        cases.append((f.name, low - (0.5 if is_float else 1)))
        if is_float:
            cases.append((f.name, float("nan")))
        cases.append((f.name, "ten"))
    return cases


BAD_VALUES = _bad_values()


@pytest.mark.parametrize(("field", "value"), BAD_VALUES, ids=[f"{f}={v!r}" for f, v in BAD_VALUES])
def test_every_config_field_refuses_a_value_out_of_its_range_naming_it(field: str, value: Any) -> None:
    from trainers.config import build_config

    with pytest.raises(ConfigError, match=field):
        build_config({field: value})


def test_the_field_battery_is_not_empty() -> None:
    assert len(BAD_VALUES) >= 40


# ---------------------------------------------------------------------------- envs
def _gym(env_id: str, **kwargs: Any) -> Any:
    import gymnasium

    import lanechange  # noqa: F401  (registers the ids)
    import robotnav  # noqa: F401

    return gymnasium.make(env_id, disable_env_checker=True, **kwargs).unwrapped


def _reset(env: Any) -> Any:
    env.reset(seed=0)
    return env


def _pz(module: str, variant: str, **config: Any) -> Any:
    import importlib

    env = importlib.import_module(module).parallel_env(variant, **config)
    env.reset(seed=0)
    return env


def _batched(module: str, variant: str, num_envs: int = 2, **config: Any) -> Any:
    import importlib

    env = importlib.import_module(module).batched_env(variant, num_envs, seed=0, **config)
    env.reset(seed=0)
    return env


def _all_actions(env: Any, action: Any) -> dict[str, Any]:
    return {a: action for a in env.agents}


ENV_CASES: list[tuple[str, Callable[[], Any], type[BaseException], str]] = [
    # Gymnasium single-agent views
    ("gym-robot-action-shape", lambda: _reset(_gym("robotnav/R2-solo-v0")).step(np.zeros(3)), ValueError, "shape"),
    ("gym-robot-action-nan", lambda: _reset(_gym("robotnav/R2-solo-v0")).step(np.array([np.nan, 0.0])),
     ValueError, "finite"),
    ("gym-robot-action-inf", lambda: _reset(_gym("robotnav/R2-solo-v0")).step(np.array([np.inf, 0.0])),
     ValueError, "finite"),
    ("gym-robot-step-before-reset", lambda: _gym("robotnav/R2-solo-v0").step(np.zeros(2)), RuntimeError, "reset"),
    ("gym-robot-seed-negative", lambda: _gym("robotnav/R2-solo-v0").reset(seed=-1), ValueError, "seed"),
    ("gym-robot-seed-bool", lambda: _gym("robotnav/R2-solo-v0").reset(seed=True), ValueError, "seed"),
    ("gym-robot-unknown-agent", lambda: _gym("robotnav/R2-solo-v0", agent="middle"), ValueError, "agent"),
    ("gym-robot-agent-index", lambda: _gym("robotnav/R2-solo-v0", agent=7), ValueError, "agent index"),
    ("gym-robot-unknown-config", lambda: _gym("robotnav/R2-solo-v0", warp=1), ConfigError, "warp"),
    ("gym-robot-bad-config-value", lambda: _gym("robotnav/R2-solo-v0", max_steps=0), ConfigError, "max_steps"),
    ("gym-robot-render-mode", lambda: _gym("robotnav/R2-solo-v0", render_mode="human3d"), ValueError, "render_mode"),
    ("gym-car-action-shape", lambda: _reset(_gym("lanechange/C2-solo-v0")).step(np.zeros(5)), ValueError, "shape"),
    ("gym-car-action-nan", lambda: _reset(_gym("lanechange/C2-solo-v0")).step(np.array([0.0, np.nan])),
     ValueError, "finite"),
    ("gym-car-seed-float", lambda: _gym("lanechange/C2-solo-v0").reset(seed=1.5), ValueError, "seed"),
    ("gym-car-unknown-config", lambda: _gym("lanechange/C2-solo-v0", warp=1), ConfigError, "warp"),
    ("gym-car-bad-lanes", lambda: _gym("lanechange/C2-solo-v0", lanes=1), ConfigError, "lanes"),
    ("gym-highway-action-shape", lambda: _reset(_gym("lanechange/C2-v0")).step(np.zeros((3, 2))),
     ValueError, "one row per car"),
    ("gym-highway-action-nan", lambda: _reset(_gym("lanechange/C2-v0")).step(np.full((2, 2), np.nan)),
     ValueError, "finite"),
    ("gym-highway-step-before-reset", lambda: _gym("lanechange/C2-v0").step(np.zeros((2, 2))), RuntimeError,
     "reset"),
    ("gym-highway-seed-negative", lambda: _gym("lanechange/C2-v0").reset(seed=-3), ValueError, "seed"),
    ("gym-highway-render-mode", lambda: _gym("lanechange/C2-v0", render_mode="vr"), ValueError, "render_mode"),
    # PettingZoo parallel views
    ("pz-robot-missing-agent", lambda: _pz("robotnav", "R2").step({"left": np.zeros(2)}), ValueError, "missing"),
    ("pz-robot-extra-agent", lambda: _pz("robotnav", "R2").step({**_all_actions(_pz("robotnav", "R2"), np.zeros(2)),
                                                                 "ghost": np.zeros(2)}), ValueError, "ghost"),
    ("pz-robot-action-shape", lambda: (lambda e: e.step(_all_actions(e, np.zeros(4))))(_pz("robotnav", "R3")),
     ValueError, "shape"),
    ("pz-robot-action-nan", lambda: (lambda e: e.step(_all_actions(e, np.full(2, np.nan))))(_pz("robotnav", "R2")),
     ValueError, "finite"),
    ("pz-robot-seed-negative", lambda: _pz("robotnav", "R2").reset(seed=-1), ValueError, "seed"),
    ("pz-robot-unknown-config", lambda: _pz("robotnav", "R2", warp=1), ConfigError, "warp"),
    ("pz-robot-unknown-variant", lambda: _pz("robotnav", "R9"), ValueError, "R9"),
    ("pz-car-missing-agent", lambda: _pz("lanechange", "C2").step({}), ValueError, "missing"),
    ("pz-car-action-shape", lambda: (lambda e: e.step(_all_actions(e, np.zeros(1))))(_pz("lanechange", "C2")),
     ValueError, "shape"),
    ("pz-car-action-inf", lambda: (lambda e: e.step(_all_actions(e, np.full(2, -np.inf))))(_pz("lanechange", "C2")),
     ValueError, "finite"),
    ("pz-car-unknown-variant", lambda: _pz("lanechange", "C9"), ValueError, "C9"),
    ("pz-car-bad-config-value", lambda: _pz("lanechange", "C2", max_steps=-1), ConfigError, "max_steps"),
    ("pz-car-bad-noise", lambda: _pz("lanechange", "C2", action_noise=-0.1), ConfigError, "action_noise"),
    # the batched training env
    ("batched-num-envs-zero", lambda: _batched("robotnav", "R2", num_envs=0), ValueError, "num_envs"),
    ("batched-num-envs-negative", lambda: _batched("lanechange", "C2", num_envs=-4), ValueError, "num_envs"),
    ("batched-action-shape", lambda: _batched("robotnav", "R2").step(np.zeros((2, 3, 2))), ValueError, "shape"),
    ("batched-action-nan", lambda: _batched("lanechange", "C2").step(np.full((2, 2, 2), np.nan)), ValueError,
     "finite"),
    ("batched-seed-negative", lambda: _batched("robotnav", "R3").reset(seed=-2), ValueError, "seed"),
    ("batched-too-many-observed", lambda: _batched("robotnav", "R3", num_observed_others=9), ValueError,
     "num_observed_others"),
    ("batched-unknown-config", lambda: _batched("lanechange", "C2-fixed", warp=1), ConfigError, "warp"),
]


@pytest.mark.parametrize(("make", "error", "says"), [c[1:] for c in ENV_CASES], ids=[c[0] for c in ENV_CASES])
def test_the_envs_refuse_bad_input_with_a_named_error(
    make: Callable[[], Any], error: type[BaseException], says: str
) -> None:
    with pytest.raises(error, match=says):
        make()


# ---------------------------------------------------------------------------- scenario files
SCENARIO_CASES = [
    ("scenario-unknown-key.toml", "banking"),
    ("scenario-negative-density.toml", "density"),
    ("scenario-format-99.toml", "format"),
    ("scenario-few-lanes.toml", "lanes"),
    ("scenario-bad-share.toml", "share"),
    ("scenario-bad-default.toml", "rush"),
    ("scenario-wrong-type.toml", "length"),
    ("scenario-nan.toml", "length"),
    ("binary.toml", "binary.toml"),
    ("malformed.toml", "malformed.toml"),
    ("a-directory.toml", "a-directory.toml"),
]


@pytest.mark.parametrize(("name", "says"), SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_scenario_files_with_bad_content_are_named_errors(name: str, says: str, files: dict[str, Path]) -> None:
    from sumo_scenarios.scenario_file import ScenarioFileError, load_scenario

    with pytest.raises(ScenarioFileError, match=says):
        load_scenario(files[name])


def test_a_missing_scenario_file_is_a_named_error(tmp_path: Path) -> None:
    from sumo_scenarios.scenario_file import load_scenario

    with pytest.raises(FileNotFoundError, match=r"nope\.toml"):
        load_scenario(tmp_path / "nope.toml")


def test_the_battery_holds_at_least_a_hundred_cases() -> None:
    total = len(CLI_CASES) + len(BAD_VALUES) + len(ENV_CASES) + len(SCENARIO_CASES) + 1
    assert total >= 100, total
