"""simcore.atomic: files appear whole or not at all, readable by others, no temp left behind."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from simcore.atomic import atomic_write, atomic_write_bytes, atomic_write_text


def test_writes_text_and_bytes_with_mode_0644(tmp_path: Path) -> None:
    text = atomic_write_text(tmp_path / "sub" / "a.md", "héllo\n")
    data = atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert text.read_text(encoding="utf-8") == "héllo\n"
    assert data.read_bytes() == b"\x00\x01"
    assert stat.S_IMODE(text.stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["a.md", "b.bin"]


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = atomic_write_text(tmp_path / "result.csv", "old\n")

    def crash(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("crash mid-write")

    with pytest.raises(RuntimeError, match="crash mid-write"):
        atomic_write(target, crash)
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]


def test_temp_name_keeps_the_suffix_for_format_inference(tmp_path: Path) -> None:
    seen: list[str] = []
    atomic_write(tmp_path / "plot.png", lambda tmp: (seen.append(tmp.suffix), tmp.write_bytes(b"x")))
    assert seen == [".png"]
