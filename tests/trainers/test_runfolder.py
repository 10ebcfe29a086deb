"""The run-folder module: torch-free, the one reader of config.toml (flat or sectioned), DONE, metrics, model meta."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from trainers.config import build_config
from trainers.runfolder import (
    MetricsLog,
    RunError,
    check_model_meta,
    complete_run,
    config_path,
    final_model_path,
    is_done,
    is_run_folder,
    mark_done,
    model_meta,
    read_config,
    write_config,
)

REPO = Path(__file__).resolve().parents[2]
COMMITTED_RUNS = sorted((REPO / "results" / "paper-reproduction" / "runs").glob("*/config.toml"))


def test_importing_the_run_folder_module_does_not_import_torch() -> None:
    code = "import sys, trainers.runfolder; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_config_is_written_sectioned_and_read_back(tmp_path: Path) -> None:
    cfg = build_config({"env": "R3", "algo": "matrpo", "seed": 4, "max_kl": 0.02, "env_config": {"max_steps": 9}})
    assert not is_run_folder(tmp_path)
    write_config(tmp_path, cfg)
    text = config_path(tmp_path).read_text()
    assert "[trpo]\n" in text and "\nmax_kl = 0.02\n" in text and "[env.config]\n" in text
    assert is_run_folder(tmp_path) and read_config(tmp_path) == cfg
    assert read_config(tmp_path, {"threads": 2}).threads == 2


@pytest.mark.skipif(not COMMITTED_RUNS, reason="no committed run folders")
def test_the_committed_flat_run_configs_still_load() -> None:
    assert len(COMMITTED_RUNS) >= 12
    for path in COMMITTED_RUNS:
        cfg = read_config(path.parent)
        env, algo, seed = path.parent.name.rsplit("-", 2)
        assert (cfg.env, cfg.algo, f"s{cfg.seed}") == (env, algo, seed), path


def test_done_and_complete_run(tmp_path: Path) -> None:
    with pytest.raises(RunError, match="does not exist"):
        complete_run(tmp_path / "nothing")
    with pytest.raises(RunError, match=r"no config\.toml"):
        complete_run(tmp_path)
    write_config(tmp_path, build_config({}))
    with pytest.raises(RunError, match="incomplete"):
        complete_run(tmp_path)
    mark_done(tmp_path)
    assert is_done(tmp_path)
    with pytest.raises(RunError, match="incomplete"):  # DONE but no final model
        complete_run(tmp_path)
    final_model_path(tmp_path).parent.mkdir()
    final_model_path(tmp_path).write_bytes(b"")
    assert complete_run(tmp_path) == (build_config({}), final_model_path(tmp_path))


def test_a_model_file_that_disagrees_with_the_config_is_named_with_the_field() -> None:
    cfg = build_config({"env": "R2", "algo": "iatrpo", "seed": 1, "env_config": {"max_steps": 50}})
    meta = model_meta(cfg, 2, ["left", "right"])
    check_model_meta(meta, cfg, Path("run/final/model.pt"), Path("run/config.toml"))
    check_model_meta({"stage": 2}, cfg, Path("m"), Path("c"))  # older files without the fields: nothing to compare
    for field, value in (("env", "R3"), ("algo", "matrpo"), ("seed", 2), ("env_config", {})):
        with pytest.raises(RunError, match=rf"'run/final/model.pt' has {field} = .* but 'run/config.toml' has {field}"):
            check_model_meta({**meta, field: value}, cfg, Path("run/final/model.pt"), Path("run/config.toml"))


def test_metrics_log_appends_and_truncates(tmp_path: Path) -> None:
    log = MetricsLog(tmp_path / "metrics.csv", ["iteration", "kl"])
    for i in range(1, 4):
        log.append({"iteration": i, "kl": 0.5 / i})
    log.append({"iteration": 4, "kl": float("nan")})
    assert (tmp_path / "metrics.csv").read_text() == "iteration,kl\n1,0.5\n2,0.25\n3,0.166667\n4,nan\n"
    log.truncate(2)
    assert (tmp_path / "metrics.csv").read_text() == "iteration,kl\n1,0.5\n2,0.25\n"
    MetricsLog(tmp_path / "metrics.csv", ["iteration", "kl"])  # an existing file is kept
    assert (tmp_path / "metrics.csv").read_text().count("\n") == 3
