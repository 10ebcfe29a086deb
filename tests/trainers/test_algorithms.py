"""The algorithm interface: one registry, each algorithm's phases, specs and policy view; no name checks elsewhere."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from simcore.observation import ObservationLayout
from trainers.algorithms import ALGORITHMS, IATRPO, Algorithm, get_algorithm, register
from trainers.config import build_config
from trainers.model_spec import ModelSettings
from trainers.models import ActorCritic

TRAINERS = Path(__file__).resolve().parents[2] / "trainers"
SETTINGS = ModelSettings(hidden=(8,), init_log_std=0.0, obs_clip=10.0, normalize=True)


def test_the_registry_holds_the_three_algorithms_in_the_papers_order() -> None:
    assert ALGORITHMS == ("matrpo", "iatrpo", "independent")
    assert [get_algorithm(a).title for a in ALGORITHMS] == ["MATRPO", "IATRPO", "Independent TRPO"]
    assert [get_algorithm(a).has_single_agent_module for a in ALGORITHMS] == [False, True, False]
    with pytest.raises(ValueError, match=r"unknown algorithm 'ppo'; choose one of \['matrpo', 'iatrpo'"):
        get_algorithm("ppo")
    with pytest.raises(ValueError, match="already registered"):
        register(IATRPO())


@pytest.mark.parametrize("algo", ["matrpo", "independent"])
def test_single_phase_algorithms_train_one_phase_in_the_run_folder(algo: str) -> None:
    cfg = build_config({"algo": algo, "iterations": 7, "max_kl": 0.02})
    (phase,) = get_algorithm(algo).phases(cfg, Path("run"))
    assert (phase.stage, phase.directory, phase.iterations, phase.solo, phase.max_kl, phase.offset) == (
        0, Path("run"), 7, False, 0.02, 0)
    assert not phase.on_previous and get_algorithm(algo).pretrained(cfg) is None


def test_iatrpo_trains_a_solo_stage_then_a_stage_on_top_of_it() -> None:
    iatrpo = get_algorithm("iatrpo")
    cfg = build_config({"stage1_iterations": 3, "stage2_iterations": 5, "max_kl": 0.02, "stage2_max_kl": 0.005})
    one, two = iatrpo.phases(cfg, Path("run"))
    assert (one.stage, one.directory, one.iterations, one.solo, one.max_kl, one.offset, one.on_previous) == (
        1, Path("run/stage1"), 3, True, 0.02, 0, False)
    assert (two.stage, two.directory, two.iterations, two.solo, two.max_kl, two.offset, two.on_previous) == (
        2, Path("run"), 5, False, 0.005, 3, True)
    reuse = build_config({"stage1_dir": "runs/other", "stage2_iterations": 5})
    (only,) = iatrpo.phases(reuse, Path("run"))
    assert (only.stage, only.offset, only.on_previous) == (2, 0, True)
    pretrained = iatrpo.pretrained(reuse)
    assert pretrained is not None and pretrained.stage == 1
    assert pretrained.directories == (Path("runs/other"), Path("runs/other/stage1"))


def test_each_algorithm_builds_its_model_and_policy_view() -> None:
    layout = ObservationLayout(1)
    matrpo = get_algorithm("matrpo").model_spec(0, layout, 2, SETTINGS)
    assert matrpo.central_critic and matrpo.central_extra == layout.size + 2
    assert get_algorithm("independent").model_spec(0, layout, 2, SETTINGS).actor_cols == tuple(range(layout.size))
    iatrpo = get_algorithm("iatrpo")
    sa = iatrpo.model_spec(1, layout, 2, SETTINGS)
    assert sa.actor_cols == tuple(range(10)) and sa.base is None
    with pytest.raises(ValueError, match="stage-1 model spec"):
        iatrpo.model_spec(2, layout, 2, SETTINGS)
    ma = ActorCritic(iatrpo.model_spec(2, layout, 2, SETTINGS, base=sa))
    assert iatrpo.policy_view(ma) is ma and iatrpo.policy_view(ma, sa_only=True) is ma.base
    with pytest.raises(ValueError, match="stage-1 model"):
        iatrpo.policy_view(ActorCritic(sa), sa_only=True)
    model = ActorCritic(matrpo)
    assert get_algorithm("matrpo").policy_view(model) is model
    with pytest.raises(ValueError, match=r"sa_only=True needs .* this one is 'matrpo'"):
        get_algorithm("matrpo").policy_view(model, sa_only=True)


def test_no_algorithm_name_is_compared_outside_the_algorithms_module() -> None:
    """``algo == "iatrpo"``-style checks belong to the Algorithm implementations (the evaluation layer aside)."""
    found = []
    for path in sorted(TRAINERS.rglob("*.py")):
        if path.name == "algorithms.py" or "evaluation" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare):
                names = [c.value for c in (node.left, *node.comparators) if isinstance(c, ast.Constant)]
                if any(name in ALGORITHMS for name in names):
                    found.append(f"{path.relative_to(TRAINERS)}:{node.lineno}")
    assert found == []


def test_an_algorithm_must_say_its_phases_and_models() -> None:
    class Incomplete(Algorithm):
        name = "incomplete"
        title = "Incomplete"

    with pytest.raises(TypeError, match="abstract"):
        Incomplete()  # type: ignore[abstract]
