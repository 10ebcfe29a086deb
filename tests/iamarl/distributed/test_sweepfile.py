"""The sweep file parser and the trial expansion (no Ray needed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from iamarl.distributed.sweepfile import Choice, Range, SweepFileError, Trial, parse_sweep
from simcore.config import ConfigError

EXAMPLE = Path(__file__).resolve().parents[3] / "trainers" / "sweeps" / "example.toml"


def sweep_of(**tables: Any) -> Any:
    data: dict[str, Any] = {"sweep": {"envs": ["R2"], "algos": ["matrpo"], **tables.pop("sweep", {})}}
    data.update(tables)
    return parse_sweep(data, path="test.toml")


def test_the_example_file_parses_into_its_grid_of_eight_trials() -> None:
    sweep = parse_sweep(EXAMPLE)
    trials = sweep.trials()
    assert len(trials) == 8 and sweep.search == "grid" and sweep.swept == ["stage2_max_kl", "vf_stepsize"]
    assert [t.index for t in trials] == list(range(8))
    assert len({t.name for t in trials}) == 8 and trials[0].name == "t000-R2-iatrpo-s0"
    assert {(t.values["stage2_max_kl"], t.values["vf_stepsize"]) for t in trials} == {
        (a, b) for a in (0.005, 0.02) for b in (0.0003, 0.003)}
    assert all(t.overrides["stage1_iterations"] == 20 and t.overrides["stage2_max_kl"] == t.values["stage2_max_kl"]
               for t in trials)


def test_the_grid_crosses_envs_algos_seeds_and_every_field() -> None:
    sweep = sweep_of(sweep={"envs": ["R2", "R3"], "algos": ["matrpo", "independent"], "seeds": [0, 4]},
                     grid={"max_kl": [0.01, 0.02, 0.03], "hidden": [[8], [16, 16]]})
    trials = sweep.trials()
    assert len(trials) == 2 * 2 * 2 * 3 * 2
    combos = {(t.env, t.algo, t.seed, t.values["max_kl"], t.values["hidden"]) for t in trials}
    assert len(combos) == len(trials)
    assert {t.seed for t in trials} == {0, 4} and (16, 16) in {t.values["hidden"] for t in trials}


def test_random_draws_are_reproducible_in_range_and_shared_by_the_seeds() -> None:
    spec = {"max_kl": {"low": 1e-3, "high": 1e-1, "log": True}, "vf_iters": {"low": 1, "high": 4},
            "entropy_coef": {"low": 0.0, "high": 0.01}, "hidden": {"choice": [[8], [16]]}}
    a = sweep_of(sweep={"seeds": 3, "samples": 20, "seed": 7}, random=spec)
    b = sweep_of(sweep={"seeds": 3, "samples": 20, "seed": 7}, random=spec)
    c = sweep_of(sweep={"seeds": 3, "samples": 20, "seed": 8}, random=spec)
    assert a.search == "random" and len(a.trials()) == 60
    assert [t.values for t in a.trials()] == [t.values for t in b.trials()]
    assert [t.values for t in a.trials()] != [t.values for t in c.trials()]
    draws = a.drawn_values()
    assert all(1e-3 <= d["max_kl"] <= 1e-1 and d["vf_iters"] in (1, 2, 3, 4) and 0 <= d["entropy_coef"] <= 0.01
               and d["hidden"] in ((8,), (16,)) for d in draws)
    assert len({d["vf_iters"] for d in draws}) > 1 and isinstance(draws[0]["vf_iters"], int)
    by_seed = {s: [t.values for t in a.trials() if t.seed == s] for s in range(3)}
    assert by_seed[0] == by_seed[1] == by_seed[2]  # the seeds replicate each drawn configuration


def test_a_log_range_draws_uniformly_in_the_log() -> None:
    rng = np.random.default_rng(0)
    values = np.log10([Range(1e-4, 1.0, log=True).draw(rng) for _ in range(4000)])
    assert abs(float(np.mean(values < -2)) - 0.5) < 0.05  # half below the geometric midpoint
    assert Choice((1, 2)).draw(rng) in (1, 2)


def test_a_trial_round_trips_through_a_dict() -> None:
    trial = sweep_of(grid={"max_kl": [0.01]}).trials()[0]
    assert Trial.from_dict(trial.to_dict()) == trial


def test_optuna_searches_one_env_algo_and_seed() -> None:
    sweep = sweep_of(sweep={"search": "optuna", "samples": 5}, random={"max_kl": {"low": 0.001, "high": 0.1}})
    assert sweep.trial_count() == 5 and sweep.trials()[0].values == {}


BAD: list[tuple[str, dict[str, Any], str]] = [
    ("unknown-field-grid", {"grid": {"max_kll": [1]}}, "[grid] max_kll: unknown field"),
    ("unknown-field-fixed", {"fixed": {"warp": 9}}, "[fixed] warp: unknown field"),
    ("unknown-field-random", {"random": {"warp": {"low": 0, "high": 1}}}, "[random] warp: unknown field"),
    ("env-is-not-swept", {"grid": {"env": ["R3"]}}, "[grid] env: unknown field"),
    ("empty-grid", {"grid": {"max_kl": []}}, "empty grid"),
    ("grid-not-a-list", {"grid": {"max_kl": 0.01}}, "must be a list"),
    ("low-above-high", {"random": {"max_kl": {"low": 0.1, "high": 0.01}}}, "low > high"),
    ("log-range-not-positive", {"random": {"max_kl": {"low": 0.0, "high": 0.1, "log": True}}}, "low > 0"),
    ("range-not-finite", {"random": {"max_kl": {"low": 0.0, "high": math.inf}}}, "finite"),
    ("range-missing-high", {"random": {"max_kl": {"low": 0.01}}}, "give low and high"),
    ("empty-choice", {"random": {"hidden": {"choice": []}}}, "non-empty list"),
    ("unknown-table", {"grids": {"max_kl": [1]}}, "unknown table"),
    ("unknown-sweep-key", {"sweep": {"sampels": 3}}, "unknown key"),
    ("unknown-env", {"sweep": {"envs": ["R9"]}}, "unknown ['R9']"),
    ("unknown-algo", {"sweep": {"algos": ["ppo"]}}, "unknown ['ppo']"),
    ("no-seeds", {"sweep": {"seeds": 0}}, "seeds"),
    ("bad-search", {"sweep": {"search": "bayes"}}, "search"),
    ("bad-scheduler", {"sweep": {"scheduler": "hyperband"}}, "scheduler"),
    ("bad-mode", {"sweep": {"mode": "best"}}, "mode"),
    ("zero-samples", {"sweep": {"samples": 0}}, "samples"),
    ("grid-with-random", {"sweep": {"search": "grid"}, "random": {"max_kl": {"low": 0.01, "high": 0.1}}},
     "[random] table"),
    ("random-without-fields", {"sweep": {"search": "random"}}, "at least one field"),
    ("optuna-with-grid", {"sweep": {"search": "optuna"}, "grid": {"vf_iters": [1, 2]},
                          "random": {"max_kl": {"low": 0.01, "high": 0.1}}}, "[grid]"),
    ("optuna-many-seeds", {"sweep": {"search": "optuna", "seeds": 2},
                           "random": {"max_kl": {"low": 0.01, "high": 0.1}}}, "['seeds']"),
    ("field-twice", {"fixed": {"max_kl": 0.01}, "grid": {"max_kl": [0.01]}}, "more than one"),
    ("unknown-objective", {"sweep": {"objective": "score"}}, "'score' is not a metrics.csv column"),
    ("value-the-trainer-refuses", {"grid": {"max_kl": [0.01, -1.0]}}, "max_kl"),
    ("range-end-the-trainer-refuses", {"sweep": {"search": "optuna"}, "random": {"gamma": {"low": 0.9, "high": 1.5}}},
     "gamma"),
    ("bad-name", {"sweep": {"name": "a b/c"}}, "[sweep] name"),
    ("bad-asha-key", {"sweep": {"asha": {"grace": 3}}}, "[sweep.asha]"),
]


@pytest.mark.parametrize(("tables", "says"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_a_bad_sweep_file_is_a_named_error(tables: dict[str, Any], says: str) -> None:
    with pytest.raises(ConfigError) as caught:
        sweep_of(**tables)
    assert says in str(caught.value), str(caught.value)
    assert "test.toml" in str(caught.value)


def test_a_missing_or_malformed_sweep_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(SweepFileError, match="does not exist"):
        parse_sweep(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\nenvs = ")
    with pytest.raises(SweepFileError, match=r"sweep file .*bad.toml.* not valid TOML"):
        parse_sweep(bad)
