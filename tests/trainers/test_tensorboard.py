"""TensorBoard: a default dependency; asked for and missing, a named warning (never a silent skip)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import pytest

from trainers.run import TensorBoardMissingWarning, _tensorboard


def test_a_missing_tensorboard_is_a_named_warning(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # `import` of it raises ImportError
    with pytest.warns(TensorBoardMissingWarning, match=r"runtime\.tensorboard = true.*pip install tensorboard"):
        assert _tensorboard(tmp_path, True) is None
    assert not (tmp_path / "tb").exists()


def test_not_asked_for_no_warning_and_no_events(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _tensorboard(tmp_path, False) is None


def test_installed_tensorboard_writes_events(tmp_path: Path) -> None:
    pytest.importorskip("tensorboard", reason="tensorboard is a default dependency; this env predates it")
    writer = _tensorboard(tmp_path, True)
    assert writer is not None
    writer.add_scalar("success_rate", 0.5, 1)
    writer.close()
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))
