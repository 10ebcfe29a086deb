"""Partner-robust IATRPO stage 2: partners act in their slots, never teach the learner, resume exactly, bad input."""

from __future__ import annotations

import copy
import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from simcore.config import ConfigError
from simcore.registry import make_batched
from trainers.algorithms import get_algorithm
from trainers.api import train
from trainers.checkpoints import load_model_file
from trainers.config import build_config
from trainers.model_spec import ModelSettings
from trainers.models import ActorCritic, stage2_from_stage1
from trainers.partner_records import PARTNERS_FILE
from trainers.partners import PartnerPool, partner_noise_generator, partner_rng
from trainers.policy import load_run
from trainers.rollout import Collector
from trainers.runfolder import TIMING_COLUMNS, RunError, final_model_path, read_config
from trainers.update import UpdateSettings, critic_optimizer, update

TINY = {"num_envs": 8, "rollout_steps": 8, "stage1_iterations": 2, "stage2_iterations": 4, "hidden": [16, 16],
        "vf_iters": 2, "vf_minibatches": 2, "checkpoint_every": 1, "critic_thread": False}
ENV = "C2-fixed"


@pytest.fixture(scope="module")
def population(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two tiny finished IATRPO runs of C2-fixed (population A)."""
    root = tmp_path_factory.mktemp("population")
    for seed in (0, 1):
        train(ENV, "iatrpo", seed, root / f"p{seed}", TINY, progress=False)
    return [root / "p0", root / "p1"]


def _metrics(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


def _with(population: list[Path], **extra: object) -> dict:
    return {**TINY, "stage2_partners": [str(p) for p in population], **extra}


def test_a_run_with_partners_trains_and_resumes_bit_identically(tmp_path: Path, population: list[Path]) -> None:
    cfg = _with(population, checkpoint_every=2)
    full = tmp_path / "full"
    train(ENV, "iatrpo", 7, full, cfg, progress=False)
    assert (full / "DONE").is_file() and (full / PARTNERS_FILE).is_file()
    part = tmp_path / "part"
    train(ENV, "iatrpo", 7, part, cfg, progress=False, stop_after=3)  # mid stage 2
    assert not (part / "DONE").exists()
    train(ENV, "iatrpo", 7, part, cfg, progress=False)
    assert _metrics(part / "metrics.csv") == _metrics(full / "metrics.csv")
    a, b = load_model_file(final_model_path(full))[0], load_model_file(final_model_path(part))[0]
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(x, y), name
    # and the partners changed the run: the same seed in self-play trains another model
    alone = tmp_path / "alone"
    train(ENV, "iatrpo", 7, alone, TINY, progress=False)
    assert _metrics(alone / "metrics.csv")[:2] == _metrics(full / "metrics.csv")[:2]  # stage 1 is the same
    assert _metrics(alone / "metrics.csv")[2:] != _metrics(full / "metrics.csv")[2:]


def _learner_and_partners(population: list[Path]) -> tuple[ActorCritic, list[ActorCritic]]:
    partners = [load_model_file(final_model_path(p))[0] for p in population]
    for partner in partners:  # make the two partners clearly different (their MA heads start at zero)
        with torch.no_grad():
            for param in partner.actor.parameters():
                param.normal_(0.0, 0.3, generator=torch.Generator().manual_seed(len(param.flatten())))
            partner.actor.out.bias.add_(0.2 if partner is partners[0] else -0.2)
    stage1, _ = load_model_file(final_model_path(population[0] / "stage1"))
    env = make_batched(ENV, 1)
    settings = ModelSettings(hidden=(16, 16), init_log_std=0.0, obs_clip=10.0, normalize=True)
    spec = get_algorithm("iatrpo").model_spec(2, env.layout, env.num_agents, settings, stage1.spec)
    return stage2_from_stage1(stage1, spec), partners


def test_partner_envs_play_the_partners_deterministic_actions(population: list[Path]) -> None:
    learner, partners = _learner_and_partners(population)
    env = make_batched(ENV, 8, seed=3)
    pool = PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2))
    sent: list[np.ndarray] = []
    step = env.step

    def recording_step(actions: np.ndarray):  # type: ignore[no-untyped-def]
        sent.append(actions.copy())
        return step(actions)

    env.step = recording_step  # type: ignore[method-assign]
    collector = Collector(env, 40, torch.Generator().manual_seed(1), pool)
    drawn = []
    new_episodes = pool.new_episodes

    def recording_draw(rows: np.ndarray) -> None:
        new_episodes(rows)
        drawn.append(pool.current.copy())

    pool.new_episodes = recording_draw  # type: ignore[method-assign]
    current = [pool.current.copy()]
    buf = collector.collect(learner)
    # envs 0-3 are partner envs: the learner plays slot 0 in envs 0 and 2, slot 1 in envs 1 and 3
    plays = pool.partner_slots.numpy()
    assert plays[:4].tolist() == [[False, True], [True, False], [False, True], [True, False]]
    assert not plays[4:].any()
    assert not buf.active[:, plays].any()  # the learner never learns from a partner's slot
    assert buf.active[:, ~plays].any()
    done = buf.done.numpy()
    for t in range(40):
        obs = buf.obs[t]
        which = current[-1]
        for p, partner in enumerate(partners):
            rows = np.flatnonzero(which == p)
            if rows.size:
                mean, _ = partner.mean_log_std(obs[rows].transpose(0, 1))
                want = mean.detach().transpose(0, 1).clamp(-1, 1).numpy()
                mask = plays[rows]
                np.testing.assert_allclose(sent[t][rows][mask], want[mask], rtol=0, atol=1e-6)
        learner_sent = sent[t][~plays]
        np.testing.assert_array_equal(learner_sent, buf.actions[t].clamp(-1, 1).numpy()[~plays])
        if done[t].any():
            current.append(drawn[len(current) - 1])
    assert len(set(np.concatenate(current).tolist())) == 2  # both partners were drawn


def test_data_of_the_partners_slots_does_not_change_the_update(population: list[Path]) -> None:
    learner, partners = _learner_and_partners(population)
    env = make_batched(ENV, 8, seed=4)
    pool = PartnerPool(partners, 8, 2, 1.0, partner_rng(0, 2))  # every env a partner env
    buf = Collector(env, 16, torch.Generator().manual_seed(2), pool).collect(learner)
    plays = pool.partner_slots
    other = copy.deepcopy(buf)
    noise = torch.Generator().manual_seed(9)
    other.actions[:, plays] += torch.randn(other.actions[:, plays].shape, generator=noise)
    other.rewards[:, plays] += 10.0
    settings = UpdateSettings(max_kl=0.01, cg_iters=10, cg_damping=0.1, fvp_subsample=1, backtracks=10, gamma=0.99,
                              lam=0.98, entropy_coef=0.0, normalize_advantages=True, vf_iters=2, vf_minibatches=2)
    results = []
    for data in (buf, other):
        model = copy.deepcopy(learner)
        update(model, critic_optimizer(model, 1e-3), data, settings, np.random.default_rng(0))
        results.append(model.state_dict())
    for name, tensor in results[0].items():
        assert torch.equal(tensor, results[1][name]), name
    # the same perturbation in the learner's own slots does change it (the test can fail)
    other.actions[:, ~plays] += 0.5
    model = copy.deepcopy(learner)
    update(model, critic_optimizer(model, 1e-3), other, settings, np.random.default_rng(0))
    assert not torch.equal(model.state_dict()["actor.out.weight"], results[0]["actor.out.weight"])


def test_team_reward_gives_the_learner_its_partners_rewards_in_partner_envs_only(population: list[Path]) -> None:
    _, partners = _learner_and_partners(population)
    rewards = np.arange(16, dtype=np.float64).reshape(8, 2)  # [E, N]
    own = PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2))
    assert own.learner_rewards(rewards) is rewards  # the default: the paper's per-agent reward
    team = PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2), reward="team")
    got = team.learner_rewards(rewards)
    # envs 0-3 are partner envs: the learner's slot (0, 1, 0, 1) gets the env's sum, the partner's keeps its own
    want = rewards.copy()
    for env, slot in enumerate((0, 1, 0, 1)):
        want[env, slot] = rewards[env].sum()
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(got[4:], rewards[4:])  # self-play envs keep the own rewards
    assert np.array_equal(rewards, np.arange(16).reshape(8, 2))  # the env's array is left as it was
    signed = rewards - 7.5  # partners' losses (negative) are not passed on with partner-gains, their gains are
    gains = PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2), reward="partner-gains").learner_rewards(signed)
    want = signed.copy()
    for env, slot in enumerate((0, 1, 0, 1)):
        want[env, slot] = signed[env, slot] + max(signed[env, 1 - slot], 0.0)
    np.testing.assert_array_equal(gains, want)
    with pytest.raises(ValueError, match=r"stage2_partner_reward must be one of \['own', 'team', 'partner-gains'\]"):
        PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2), reward="mine")


def test_a_team_reward_run_learns_from_the_summed_rewards(tmp_path: Path, population: list[Path]) -> None:
    learner, partners = _learner_and_partners(population)
    bufs = []
    for reward in ("own", "team"):  # the same seeded steps, so the same env rewards
        pool = PartnerPool(partners, 8, 2, 0.5, partner_rng(0, 2), reward=reward)
        collector = Collector(make_batched(ENV, 8, seed=5), 30, torch.Generator().manual_seed(3), pool)
        bufs.append(collector.collect(learner))
    own, team = (b.rewards.numpy() for b in bufs)  # [T, E, N]
    np.testing.assert_array_equal(bufs[0].actions.numpy(), bufs[1].actions.numpy())
    plays = pool.partner_slots.numpy()
    learner_slot = ~plays[:4]
    np.testing.assert_allclose(team[:, :4][:, learner_slot], own[:, :4].sum(axis=2), rtol=0, atol=1e-6)
    assert not np.allclose(team[:, :4][:, learner_slot], own[:, :4][:, learner_slot])  # the partners' share counts
    np.testing.assert_array_equal(team[:, :4][:, plays[:4]], own[:, :4][:, plays[:4]])
    np.testing.assert_array_equal(team[:, 4:], own[:, 4:])  # self-play envs: own rewards
    cfg = _with(population, stage2_partner_reward="team")
    train(ENV, "iatrpo", 3, tmp_path / "team", cfg, progress=False)
    assert build_config(cfg).stage2_partner_reward == "team"
    assert (tmp_path / "team" / "DONE").is_file()
    assert 'stage2_partner_reward = "team"' in (tmp_path / "team" / "config.toml").read_text()


def test_partner_noise_spreads_the_partners_actions_around_their_mean_and_is_seeded(population: list[Path]) -> None:
    _, partners = _learner_and_partners(population)
    env = make_batched(ENV, 8, seed=6)
    obs = torch.from_numpy(env.reset()[0].astype(np.float32))
    learner_actions = torch.zeros((8, 2, 2))
    plain = PartnerPool(partners, 8, 2, 1.0, partner_rng(0, 2))
    want = plain.overlay(obs, learner_actions)
    draws = []
    for _ in range(2):
        noisy = PartnerPool(partners, 8, 2, 1.0, partner_rng(0, 2), noise=1.0,
                            noise_generator=partner_noise_generator(0, 2))
        draws.append([noisy.overlay(obs, learner_actions) for _ in range(200)])
    for a, b in zip(*draws, strict=True):
        assert torch.equal(a, b)  # same seed, same noise
    got = torch.stack(draws[0])  # [200, E, N, 2]
    plays = noisy.partner_slots
    assert torch.equal(got[:, ~plays], torch.zeros_like(got[:, ~plays]))  # the learner's slots untouched
    spread = (got[:, plays] - want[plays]).std(dim=0)
    std = float(torch.exp(partners[0].log_std).mean())
    assert 0.3 * std < float(spread.mean()) < 1.5 * std  # about the partners' own std (clipped at the box)
    state = noisy.state_dict()
    after = noisy.overlay(obs, learner_actions)
    noisy.load_state_dict(state)
    assert torch.equal(noisy.overlay(obs, learner_actions), after)  # the noise resumes exactly
    with pytest.raises(ValueError, match="no partner noise state"):
        noisy.load_state_dict(plain.state_dict())


def test_a_run_with_partner_noise_resumes_bit_identically(tmp_path: Path, population: list[Path]) -> None:
    cfg = _with(population, checkpoint_every=2, stage2_partner_noise=0.5)
    train(ENV, "iatrpo", 8, tmp_path / "full", cfg, progress=False)
    train(ENV, "iatrpo", 8, tmp_path / "part", cfg, progress=False, stop_after=3)
    train(ENV, "iatrpo", 8, tmp_path / "part", cfg, progress=False)
    assert _metrics(tmp_path / "full" / "metrics.csv") == _metrics(tmp_path / "part" / "metrics.csv")
    quiet = _with(population, checkpoint_every=2)
    train(ENV, "iatrpo", 8, tmp_path / "quiet", quiet, progress=False)
    assert _metrics(tmp_path / "quiet" / "metrics.csv") != _metrics(tmp_path / "full" / "metrics.csv")
    with pytest.raises(ConfigError, match=r"stage2_partner_noise' = 0.5 needs 'schedule.stage2_partners'"):
        build_config({"stage2_partner_noise": 0.5})
    with pytest.raises(ConfigError, match=r"stage2_partner_noise' = 3.0 is out of range"):
        build_config(_with(population, stage2_partner_noise=3.0))


def test_partners_are_drawn_per_episode_and_seeded(population: list[Path]) -> None:
    _, partners = _learner_and_partners(population)
    a = PartnerPool(partners, 64, 2, 0.25, partner_rng(3, 2))
    b = PartnerPool(partners, 64, 2, 0.25, partner_rng(3, 2))
    assert a.count == 16 and np.array_equal(a.current, b.current)
    before = a.current.copy()
    a.new_episodes(np.array([0, 1, 40, 63]))  # rows 40 and 63 are self-play envs: nothing to draw there
    assert np.array_equal(a.current[2:], before[2:])
    state = a.state_dict()
    a.new_episodes(np.arange(16))
    after = a.current.copy()
    a.load_state_dict(state)
    a.new_episodes(np.arange(16))
    assert np.array_equal(a.current, after)


def test_bad_partners_are_named_errors(tmp_path: Path, population: list[Path]) -> None:
    with pytest.raises(ConfigError, match=r"stage2_partner_share' = 1.5 is out of range"):
        build_config({"stage2_partners": [str(population[0])], "stage2_partner_share": 1.5})
    with pytest.raises(ConfigError, match=r"stage2_partner_reward' = 'mine' is not allowed"):
        build_config({"stage2_partners": [str(population[0])], "stage2_partner_reward": "mine"})
    with pytest.raises(ConfigError, match=r"stage2_partner_reward' = 'team' needs 'schedule.stage2_partners'"):
        build_config({"stage2_partner_reward": "team"})
    with pytest.raises(ConfigError, match="names a run twice"):
        build_config({"stage2_partners": [str(population[0])] * 2})
    with pytest.raises(ConfigError, match=r"'stage2_partners' is for a curriculum's stage 2; matrpo"):
        train(ENV, "matrpo", 0, tmp_path / "m", _with(population), progress=False)
    r2 = tmp_path / "r2"
    train("R2", "iatrpo", 0, r2, TINY, progress=False)
    with pytest.raises(ConfigError, match=r"stage2_partners\[1\] = .* is a run of env 'R2'; this run trains"):
        train(ENV, "iatrpo", 0, tmp_path / "x", _with([population[0], r2]), progress=False)
    assert not (tmp_path / "x" / "config.toml").exists()  # refused before anything was written
    unfinished = tmp_path / "unfinished"
    train(ENV, "iatrpo", 2, unfinished, TINY, progress=False, stop_after=1)
    with pytest.raises(RunError, match=r"stage2_partners\[0\] = .*unfinished.* is incomplete"):
        train(ENV, "iatrpo", 0, tmp_path / "y", _with([unfinished]), progress=False)


def test_a_resume_refuses_partners_that_changed(tmp_path: Path, population: list[Path]) -> None:
    copies = []
    for p in population:
        shutil.copytree(p, tmp_path / p.name)
        copies.append(tmp_path / p.name)
    run = tmp_path / "run"
    train(ENV, "iatrpo", 4, run, _with(copies), progress=False, stop_after=3)
    shutil.copy(final_model_path(population[0] / "stage1"), final_model_path(copies[1]))  # another model
    with pytest.raises(RunError, match=r"partner .*p1.* changed since this run started"):
        train(ENV, "iatrpo", 4, run, _with(copies), progress=False)
    shutil.copy(final_model_path(population[1]), final_model_path(copies[1]))  # put it back: resumes
    train(ENV, "iatrpo", 4, run, _with(copies), progress=False)
    loaded = load_run(run)
    assert loaded.algo == "iatrpo" and loaded.label == "iatrpo+partners"  # evaluation groups it apart
    assert load_run(population[0]).label == "iatrpo"


def test_only_iatrpos_stage_2_trains_with_partners() -> None:
    cfg = build_config({"stage2_partners": ["runs/a", "runs/b"], "stage2_partner_share": 0.25})
    one, two = get_algorithm("iatrpo").phases(cfg, Path("run"))
    assert (one.solo, one.partners) == (True, False) and (two.stage, two.partners) == (2, True)
    (alone,) = get_algorithm("iatrpo").phases(build_config({"stage1_dir": "runs/a"}), Path("run"))
    assert not alone.partners  # the default: the paper's self-play stage 2
    assert get_algorithm("iatrpo").label(cfg) == "iatrpo+partners"  # how reports name it
    assert get_algorithm("iatrpo").label(build_config({})) == "iatrpo"
    assert get_algorithm("matrpo").label(build_config({"algo": "matrpo"})) == "matrpo"
    with pytest.raises(ConfigError, match="must be a list of run folders"):
        build_config({"stage2_partners": [""]})


def test_a_shared_weights_partner_with_frames_acts_in_a_stack_as_it_does_alone(population: list[Path]) -> None:
    """Partners trained with share_agents (and agent frames) stack beside per-agent partners:
    each partner's action in the stack is its own model's mean."""
    _, partners = _learner_and_partners(population)
    env = make_batched(ENV, 6, seed=2)
    settings = ModelSettings(hidden=(16, 16), init_log_std=0.0, obs_clip=10.0, normalize=True, share_agents=True,
                             agent_frames=("identity", "mirror-y"), frame_centre=(0.0, 1.5))
    spec = get_algorithm("iatrpo").model_spec(1, env.layout, env.num_agents, settings)
    torch.manual_seed(4)
    shared = ActorCritic(spec)
    with torch.no_grad():
        for param in shared.actor.parameters():
            param.add_(0.3 * torch.randn_like(param))
    shared.freeze()
    models = [partners[0], shared, copy.deepcopy(shared)]
    pool = PartnerPool(models, 6, 2, 1.0, partner_rng(0, 2))
    obs = torch.from_numpy(env.reset(seed=2)[0].astype(np.float32))
    pool.current[:] = [1, 1, 2, 0, 1, 2]
    out = pool.overlay(obs, torch.zeros(6, 2, 2)).numpy()
    plays = pool.partner_slots.numpy()
    for row, k in enumerate(pool.current):
        want = models[k].mean_log_std(obs[row : row + 1].transpose(0, 1))[0].detach().transpose(0, 1)[0]
        np.testing.assert_allclose(out[row][plays[row]], want.clamp(-1, 1).numpy()[plays[row]], atol=1e-6)


def test_a_shared_weights_learner_trains_with_partners(tmp_path: Path, population: list[Path]) -> None:
    run = train(ENV, "iatrpo", 3, tmp_path / "sym", _with(population, share_agents=True,
                agent_frames=["identity", "mirror-y"], frame_centre=[0.0, 1.5]), progress=False)
    assert (run / "DONE").is_file() and (run / PARTNERS_FILE).is_file()
    assert get_algorithm("iatrpo").label(read_config(run)) == "iatrpo+symmetric+partners"
