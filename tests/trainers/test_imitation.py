"""Tests of trainers.imitation: DAgger towards the scripted teacher, its config fields, and a run that uses it."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
import torch

from lanechange.gap_acceptance import GapAcceptanceDriver
from simcore.batched_env import BatchedMultiAgentEnv
from simcore.config import ConfigError
from simcore.registry import make_batched
from trainers.algorithms import get_algorithm
from trainers.api import train
from trainers.config import build_config, parse_overrides
from trainers.imitation import IMITATION_LOG, ImitationSettings, _fit, _fit_inputs, imitate, make_teacher
from trainers.models import ActorCritic, build_spec, stage2_from_stage1
from trainers.policy import load_run
from trainers.runfolder import read_config, write_config

SETTINGS = ImitationSettings("gap-acceptance", rounds=2, epochs=3, envs=16, steps=60, minibatch=512)


def _stage2_model() -> ActorCritic:
    torch.manual_seed(0)
    env = make_batched("C2-fixed", 1, seed=0, traffic="light", observe_traffic=True, num_observed_others=2,
                       observation_radius=4.0, agent_slots="fixed")
    stage1 = ActorCritic(build_spec("iatrpo", 1, env.layout, env.num_agents, hidden=(32, 32), init_log_std=0.0,
                                    obs_clip=10.0, normalize=True))
    spec = build_spec("iatrpo", 2, env.layout, env.num_agents, hidden=(32, 32), init_log_std=0.0, obs_clip=10.0,
                      normalize=True, base=stage1.spec)
    return stage2_from_stage1(stage1, spec, -5.0)


def _make_env(level: str | None, seed: int) -> BatchedMultiAgentEnv:
    return make_batched("C2-fixed", SETTINGS.envs, seed=seed, traffic=level or "light", observe_traffic=True,
                        num_observed_others=2, observation_radius=4.0, agent_slots="fixed")


def _teacher_rollout() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Observations, teacher actions and active masks of 60 teacher-driven steps in 16 medium-traffic envs."""
    env = _make_env("medium", 99)
    obs, _ = env.reset(seed=99)
    teacher = GapAcceptanceDriver(env)
    rows: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
    for _ in range(60):
        label = teacher.act().copy()
        rows.append((torch.from_numpy(obs.astype("float32")), torch.from_numpy(label.astype("float32")),
                     torch.from_numpy(env.active.copy())))
        obs, *_ = env.step(label)
    return tuple(torch.cat([r[i] for r in rows]) for i in range(3))  # type: ignore[return-value]


def _squared_error(model: ActorCritic, obs: torch.Tensor, labels: torch.Tensor, active: torch.Tensor) -> float:
    with torch.no_grad():
        mean, _ = model.mean_log_std(obs.transpose(0, 1))
    err = ((mean.transpose(0, 1) - labels) ** 2).sum(-1)
    return float(err[active].mean())


def test_dagger_fits_the_ma_module_to_the_teacher_and_leaves_the_sa_module_alone(tmp_path: Path) -> None:
    model = _stage2_model()
    assert model.base is not None
    base_before = {k: v.clone() for k, v in model.base.state_dict().items()}
    ma_before = [p.clone() for p in model.actor.parameters()]
    obs, labels, active = _teacher_rollout()
    error_before = _squared_error(model, obs, labels, active)
    records = imitate(model, _make_env, ["light", "medium"], SETTINGS, seed=3, log_path=tmp_path / IMITATION_LOG)
    assert [r["round"] for r in records] == [0, 1, 2]
    assert records[0]["driver"] == "teacher" and records[1]["driver"] == "policy"
    assert records[-1]["rows"] == 3 * 2 * SETTINGS.steps * SETTINGS.envs
    # on fresh teacher episodes the imitated policy is much nearer the teacher than the SA module alone
    assert _squared_error(model, obs, labels, active) < 0.6 * error_before
    for key, value in model.base.state_dict().items():
        torch.testing.assert_close(value, base_before[key], rtol=0, atol=0, msg=key)
    assert any(not torch.equal(a, b) for a, b in zip(ma_before, model.actor.parameters(), strict=True))
    logged = json.loads((tmp_path / IMITATION_LOG).read_text())
    assert logged["levels"] == ["light", "medium"] and len(logged["rounds"]) == 3
    # seeded: the same call gives the same weights bit for bit
    again = _stage2_model()
    imitate(again, _make_env, ["light", "medium"], SETTINGS, seed=3)
    for a, b in zip(model.state_dict().values(), again.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def _rows_each_minibatch_fits(fit: str, rows: int, epoch_rows: int, epochs: int) -> list[list[int]]:
    """The row numbers of every minibatch ``_fit`` trains on (row ``i``'s first feature is ``i``)."""
    model = _stage2_model()
    n = model.spec.num_agents
    inputs = torch.zeros(rows, n, model.actor_inputs(torch.zeros(n, 1, model.spec.obs_dim)).shape[-1])
    inputs[:, :, 0] = torch.arange(rows, dtype=torch.float32).unsqueeze(-1)
    seen: list[list[int]] = []
    forward = model.head

    def recording(x: torch.Tensor) -> torch.Tensor:
        seen.append([int(v) for v in x[0, :, 0]])
        return forward(x)

    setattr(model, "head", recording)  # noqa: B010 (an instance attribute shadows the method)
    settings = ImitationSettings("gap-acceptance", epochs=epochs, minibatch=3, fit=fit)
    error = _fit(model, inputs, torch.zeros(rows, n, 2), torch.zeros(rows, n, 2), torch.ones(rows, n, dtype=torch.bool),
                 settings, epoch_rows, torch.Generator().manual_seed(0))
    assert error == error  # a number, not nan
    return seen


def test_an_all_rows_epoch_is_one_pass_over_every_row() -> None:
    batches = _rows_each_minibatch_fits("all-rows", rows=10, epoch_rows=10, epochs=3)
    assert [len(b) for b in batches] == [3, 3, 3, 1] * 3
    for epoch in range(3):
        assert sorted(itertools.chain.from_iterable(batches[4 * epoch:4 * epoch + 4])) == list(range(10))


def test_a_one_round_epoch_draws_that_many_rows_from_all_rows_without_replacement() -> None:
    # 4 epochs of 5 rows from 10: two permutations of all 10 rows, so every row exactly twice
    batches = _rows_each_minibatch_fits("one-round", rows=10, epoch_rows=5, epochs=4)
    assert [len(b) for b in batches] == [3, 2, 3, 2, 3, 2, 3, 2]
    drawn = list(itertools.chain.from_iterable(batches))
    assert sorted(drawn[:10]) == list(range(10)) and sorted(drawn[10:]) == list(range(10))
    assert drawn[:10] != drawn[10:]  # a fresh permutation each time


def test_one_round_fits_cost_the_same_every_round() -> None:
    fitted: list[int] = []
    model = _stage2_model()
    forward = model.head

    def recording(x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled():  # the fit's minibatches, not the policy's rollout
            fitted.append(x.shape[1])
        return forward(x)

    setattr(model, "head", recording)  # noqa: B010 (an instance attribute shadows the method)
    settings = ImitationSettings("gap-acceptance", rounds=2, epochs=2, envs=16, steps=60, minibatch=512,
                                 fit="one-round")
    records = imitate(model, _make_env, ["light"], settings, seed=3)
    per_round = settings.steps * settings.envs
    assert sum(fitted) == 3 * settings.epochs * per_round
    assert [r["rows"] for r in records] == [per_round, 2 * per_round, 3 * per_round]
    with pytest.raises(ValueError, match="fit"):
        imitate(_stage2_model(), _make_env, ["light"], ImitationSettings("gap-acceptance", fit="half"), seed=0)


def test_the_fit_sees_exactly_the_policy_mean_of_its_rows() -> None:
    # the fit runs the MA actor on stored normalised inputs plus the stored SA mean (_fit_inputs);
    # that must be the policy's own mean of those rows, bit for bit, so the fit fits the policy
    model = _stage2_model()
    assert model.base is not None
    obs, _, active = _teacher_rollout()
    model.update_normalizers(obs.transpose(0, 1), None, active.transpose(0, 1))
    with torch.no_grad():
        n = model.spec.num_agents
        inputs = torch.zeros(obs.shape[0], n, model.actor_inputs(obs[:1].transpose(0, 1)).shape[-1])
        base = torch.zeros(obs.shape[0], n, 2)
        _fit_inputs(model, obs, inputs, base)
        model.actor.out.bias.add_(0.25)  # a nonzero MA residual, so both parts count
        fitted = model.head(inputs.transpose(0, 1)) + base.transpose(0, 1)
        policy, _ = model.mean_log_std(obs.transpose(0, 1))
    torch.testing.assert_close(fitted, policy, rtol=0, atol=0)


def test_the_fits_run_on_fit_threads_and_the_thread_count_comes_back() -> None:
    model = _stage2_model()
    during: set[int] = set()
    forward = model.head

    def recording(x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled():  # the fit's minibatches
            during.add(torch.get_num_threads())
        return forward(x)

    setattr(model, "head", recording)  # noqa: B010 (an instance attribute shadows the method)
    before = torch.get_num_threads()
    settings = ImitationSettings("gap-acceptance", rounds=1, epochs=1, envs=SETTINGS.envs, steps=20, minibatch=64)
    imitate(model, _make_env, ["light"], settings, seed=0, fit_threads=before + 1)
    assert during == {before + 1}
    assert torch.get_num_threads() == before


def test_imitation_needs_a_stage2_model() -> None:
    env = make_batched("C2-fixed", 1, seed=0)
    stage1 = ActorCritic(build_spec("iatrpo", 1, env.layout, env.num_agents, hidden=(8,), init_log_std=0.0,
                                    obs_clip=10.0, normalize=True))
    with pytest.raises(ValueError, match="stage-2"):
        imitate(stage1, _make_env, ["light"], SETTINGS, seed=0)


@pytest.mark.parametrize(("overrides", "message"), [
    (["env=merge", "stage2_teacher=gap-acceptance"], "straight roads"),
    (["env=R2", "stage2_teacher=gap-acceptance"], "lane changes only"),
    (["stage2_teacher=idm"], "stage2_teacher"),
    (["stage2_teacher=gap-acceptance", "stage2_teacher_rounds=-1"], "stage2_teacher_rounds"),
    (["stage2_teacher=gap-acceptance", "stage2_teacher_late_slope=-1"], "stage2_teacher_late_slope"),
    (["stage2_teacher_late_slope=0.45"], "stage2_teacher_late_slope.*needs 'schedule.stage2_teacher'"),
    (["stage2_teacher_hurry_x=12"], "stage2_teacher_hurry_x.*needs 'schedule.stage2_teacher'"),
    (["stage2_teacher_rounds=12"], "stage2_teacher_rounds.*needs 'schedule.stage2_teacher'"),
    (["stage2_teacher_fit=one-round"], "stage2_teacher_fit.*needs 'schedule.stage2_teacher'"),
    (["stage2_teacher=gap-acceptance", "stage2_teacher_fit=some"], "stage2_teacher_fit.*all-rows"),
])
def test_bad_teacher_settings_are_named_errors(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build_config(parse_overrides(overrides))


@pytest.mark.parametrize("algo", ["matrpo", "independent"])
def test_a_teacher_for_an_algorithm_without_stage_2_is_a_named_error(tmp_path: Path, algo: str) -> None:
    cfg = build_config(parse_overrides([f"algo={algo}", "stage2_teacher=gap-acceptance"]))
    with pytest.raises(ConfigError, match="stage2_teacher"):
        get_algorithm(algo).phases(cfg, tmp_path)


def test_a_run_continuing_a_teacher_run_is_labelled_with_the_teacher(tmp_path: Path) -> None:
    taught = tmp_path / "taught"
    taught.mkdir()
    write_config(taught, build_config(parse_overrides(["stage2_teacher=gap-acceptance"])))
    continued = build_config(parse_overrides([f"stage2_init={taught}", "env_config.traffic=heavy"]))
    assert get_algorithm("iatrpo").label(continued) == "iatrpo+teacher"
    again = tmp_path / "again"  # and further back
    again.mkdir()
    write_config(again, continued)
    assert get_algorithm("iatrpo").label(build_config(parse_overrides([f"stage2_init={again}"]))) == "iatrpo+teacher"
    # a stage2_init that is not (or no longer) a run folder: the run's own label
    assert get_algorithm("iatrpo").label(build_config(parse_overrides([f"stage2_init={tmp_path}"]))) == "iatrpo"


def test_teacher_levels_are_the_curriculum_then_the_run_level() -> None:
    cfg = build_config(parse_overrides(["env_config.traffic=medium", 'traffic_curriculum=["light", "medium"]',
                                        "curriculum_iterations=[2, 2]", "stage2_teacher=gap-acceptance"]))
    assert cfg.teacher_levels == ("light", "medium")
    assert get_algorithm("iatrpo").label(cfg) == "iatrpo+teacher"
    chosen = build_config(parse_overrides(["stage2_teacher=gap-acceptance", 'stage2_teacher_levels=["heavy", "none"]']))
    assert chosen.teacher_levels == ("heavy", "none")
    with pytest.raises(ConfigError, match="stage2_teacher_levels"):
        build_config(parse_overrides(["stage2_teacher=gap-acceptance", 'stage2_teacher_levels=["rush-hour"]']))


TINY = {"num_envs": 4, "rollout_steps": 8, "stage1_iterations": 2, "stage2_iterations": 3, "hidden": [16, 16],
        "vf_iters": 2, "vf_minibatches": 2, "checkpoint_every": 1, "stage2_teacher": "gap-acceptance",
        "stage2_teacher_rounds": 1, "stage2_teacher_epochs": 2, "stage2_teacher_envs": 8,
        "stage2_teacher_steps": 30, "env_config": {"traffic": "light"}}


def test_a_run_with_a_teacher_imitates_once_and_resumes_bit_identically(tmp_path: Path) -> None:
    full = train("C2-fixed", "iatrpo", 2, tmp_path / "full", TINY, progress=False)
    log = full / IMITATION_LOG  # stage 2 is the run folder itself
    assert log.is_file() and len(json.loads(log.read_text())["rounds"]) == 2
    part = tmp_path / "part"
    train("C2-fixed", "iatrpo", 2, part, TINY, progress=False, stop_after=3)  # stops inside stage 2
    train("C2-fixed", "iatrpo", 2, part, TINY, progress=False)
    a, b = load_run(full), load_run(part)
    obs = torch.zeros(5, a.policies[0].obs_dim).normal_(generator=torch.Generator().manual_seed(0)).numpy()
    for pa, pb in zip(a.policies, b.policies, strict=True):
        assert (pa.act(obs) == pb.act(obs)).all()


def test_the_driver_settings_of_the_config_reach_the_teacher(tmp_path: Path) -> None:
    late = {**TINY, "stage2_teacher_rounds": 0, "stage2_iterations": 1, "stage2_teacher_late_slope": 0.45,
            "stage2_teacher_hurry_x": 12.0}
    run = train("C2-fixed", "iatrpo", 0, tmp_path / "late", late, progress=False)
    assert json.loads((run / IMITATION_LOG).read_text())["settings"]["options"] == {"hurry_x": 12.0, "late_slope": 0.45}
    driver = make_teacher("gap-acceptance", _make_env("light", 0), {"late_slope": 0.45, "hurry_x": 12.0})
    assert isinstance(driver, GapAcceptanceDriver) and (driver.late_slope, driver.hurry_x) == (0.45, 12.0)


def test_the_teacher_flag_picks_the_teacher_config_and_names_the_run(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from iamarl.cli import main

    monkeypatch.chdir(tmp_path)
    small = ["stage1_iterations=1", "stage2_iterations=1", "curriculum_iterations=[1, 1]", "num_envs=2",
             "rollout_steps=8", "tensorboard=false", "stage2_teacher_rounds=0", "stage2_teacher_envs=4",
             "stage2_teacher_steps=10"]
    argv = ["train", "--env", "C2-fixed", "--algo", "iatrpo", "--traffic", "medium", "--teacher", "--no-progress"]
    assert main([*argv, *(x for item in small for x in ("--set", item))]) == 0
    run_dir = tmp_path / "runs" / "C2-fixed-traffic-iatrpo+teacher-s0"
    assert read_config(run_dir).stage2_teacher == "gap-acceptance"
    assert (run_dir / "curriculum" / "1-light" / IMITATION_LOG).is_file()
    assert load_run(run_dir).label == "iatrpo+teacher"
    assert main(["train", "--env", "C2-fixed", "--algo", "iatrpo", "--teacher"]) == 2  # needs --traffic
