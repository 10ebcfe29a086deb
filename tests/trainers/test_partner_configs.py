"""The tuned partner-robust configs (``trainers/configs/<env>-partners-iatrpo.toml``) and
``iamarl train --partners``: the population follows its documented rule, the flag picks the
config and names the run folder, and its misuse is a named error."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import pytest

from simcore.config import ConfigError
from trainers.api import CONFIG_DIR, config_file_parts, partners_config_file, resolve_config, variant_config_file
from trainers.runfolder import is_done, read_config

ROOT = CONFIG_DIR.parent.parent
REPRODUCTION = ROOT / "results" / "paper-reproduction"
HELD_OUT = {("iatrpo", 3), ("iatrpo", 4)}
TINY = ["--set", "stage1_iterations=1", "--set", "stage2_iterations=1", "--set", "num_envs=4",
        "--set", "rollout_steps=8", "--set", "tensorboard=false", "--no-progress"]


def _self_play_success(env: str) -> dict[tuple[str, int], float]:
    with (REPRODUCTION / "per_run.csv").open(newline="") as f:
        return {(r["algo"], int(r["seed"])): float(r["value"]) for r in csv.DictReader(f)
                if r["env"] == env and r["metric"] == "success"}


@pytest.mark.parametrize(("env", "bar", "stage2"), [("C2-fixed", 0.99, 800), ("R2", 0.99, 800), ("R3", 0.95, 800),
                                                    ("C2", 0.95, 2000)])
def test_the_population_is_every_run_above_the_bar_but_the_held_out_seeds(env: str, bar: float, stage2: int) -> None:
    cfg = resolve_config(env, "iatrpo", 10, None, partners_config_file(env, "iatrpo"))
    plain = resolve_config(env, "iatrpo", 10)
    assert cfg.stage2_partner_share == 0.75 and cfg.stage2_iterations == stage2 == 2 * plain.stage2_iterations
    assert dataclasses.replace(cfg, stage2_partners=(), stage2_partner_share=plain.stage2_partner_share,
                               stage2_iterations=plain.stage2_iterations) == plain  # the rest is the tuned config
    assert f">= {round(100 * bar)} %" in partners_config_file(env, "iatrpo").read_text()
    named = set()
    for given in cfg.stage2_partners:
        folder = ROOT / given
        assert not Path(given).is_absolute() and is_done(folder), given
        partner = read_config(folder)
        assert partner.env == env
        named.add((partner.algo, partner.seed))
    success = _self_play_success(env)
    assert named == {run for run, value in success.items() if value >= bar} - HELD_OUT
    assert not named & HELD_OUT


def test_the_second_generation_adds_the_first_generation_runs_to_the_population() -> None:
    first = resolve_config("C2-fixed", "iatrpo", 20, None, partners_config_file("C2-fixed", "iatrpo"))
    second = resolve_config("C2-fixed", "iatrpo", 20, None, CONFIG_DIR / "C2-fixed-partners-gen2-iatrpo.toml")
    gen1 = tuple(f"results/cross-play/runs/C2-fixed-iatrpo+partners-s{s}" for s in range(10, 15))
    assert second.stage2_partners == first.stage2_partners + gen1
    assert dataclasses.replace(second, stage2_partners=first.stage2_partners) == first
    for given in gen1:
        partner = read_config(ROOT / given)
        assert is_done(ROOT / given) and partner.stage2_partners  # partner-trained runs themselves
        held_out = [p for p in partner.stage2_partners if p.endswith(("iatrpo-s3", "iatrpo-s4"))]
        assert not held_out, held_out


def test_the_partners_flag_trains_with_the_config_into_its_own_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from iamarl.cli import main

    monkeypatch.chdir(ROOT)  # the config's partner paths are relative to the repository root
    run_dir = tmp_path / "robust"
    assert main(["train", "--env", "C2-fixed", "--algo", "iatrpo", "--partners", "--seed", "3",
                 "--run-dir", str(run_dir), *TINY]) == 0
    recorded = json.loads((run_dir / "partners.json").read_text())["partners"]
    assert tuple(p["path"] for p in recorded) == read_config(run_dir).stage2_partners
    assert len(recorded) == 9 and read_config(run_dir).stage2_partner_share == 0.75

    monkeypatch.chdir(tmp_path)  # the default folder name, with one partner given by its absolute path
    partner = str(REPRODUCTION / "runs" / "C2-fixed-iatrpo-s0")
    assert main(["train", "--env", "C2-fixed", "--algo", "iatrpo", "--partners", *TINY,
                 "--set", f"stage2_partners=[{json.dumps(partner)}]"]) == 0
    assert is_done(tmp_path / "runs" / "C2-fixed-iatrpo+partners-s0")


def test_misuse_of_the_partners_flag_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from iamarl.cli import main

    base = ["train", "--env", "C2-fixed", "--partners", "--run-dir", str(tmp_path / "r"), *TINY]
    assert main([*base, "--algo", "matrpo"]) == 2  # only IATRPO has a stage 2 to train with partners
    assert "no tuned partners config for C2-fixed x matrpo" in capsys.readouterr().err
    assert main([*base, "--algo", "iatrpo", "--traffic", "light"]) == 2
    assert "--partners and --traffic are separate tuned configs" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=r"no tuned partners config for R4 x iatrpo .* tuned ones: "
                                          r"\['C2-fixed-partners-iatrpo.toml', "
                                          r"'C2-partners-iatrpo.toml', 'R2-partners-iatrpo.toml', "
                                          r"'R3-partners-iatrpo.toml'\]"):
        partners_config_file("R4", "iatrpo")


def test_config_file_names_say_their_env_variant_and_algorithm() -> None:
    assert config_file_parts("C2-fixed-iatrpo.toml") == ("C2-fixed", None, "iatrpo")
    assert config_file_parts("C2-fixed-traffic-matrpo.toml") == ("C2-fixed", "traffic", "matrpo")
    assert config_file_parts("R2-partners-iatrpo.toml") == ("R2", "partners", "iatrpo")
    gen2 = CONFIG_DIR / "C2-fixed-partners-gen2-iatrpo.toml"
    assert config_file_parts(gen2) == ("C2-fixed", "partners-gen2", "iatrpo")
    assert variant_config_file("C2-fixed", "iatrpo", "partners-gen2").name == "C2-fixed-partners-gen2-iatrpo.toml"
