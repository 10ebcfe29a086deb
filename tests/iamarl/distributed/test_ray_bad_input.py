"""The issue's bad inputs for ``reproduce --backend ray`` and ``iamarl sweep``: each a named error, exit code 2,
no traceback, before anything starts (no folder made, nothing trained). Beside ``tests/test_bad_input.py``.

An unreachable ``--address`` is a free port on 127.0.0.1: no traffic leaves the machine.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from iamarl.distributed.address import ClusterAddressError, check_reachable, parse_address


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from iamarl.cli import main

    try:
        code = main(argv)
    except SystemExit as stop:
        code = int(stop.code) if isinstance(stop.code, int) else 2
    return code, capsys.readouterr().err


GOOD_SWEEP = '[sweep]\nenvs = ["R2"]\nalgos = ["matrpo"]\n[fixed]\niterations = 1\n'
SWEEPS = {
    "unknown-field.toml": GOOD_SWEEP + "[grid]\nmax_kll = [0.01]\n",
    "empty-grid.toml": GOOD_SWEEP + "[grid]\nmax_kl = []\n",
    "low-above-high.toml": GOOD_SWEEP + "[random]\nmax_kl = {low = 0.1, high = 0.01}\n",
    "good.toml": GOOD_SWEEP + "[grid]\nmax_kl = [0.01]\n",
}
UNREACHABLE = "127.0.0.1:{port}"
REPRODUCE = ["reproduce", "--envs", "R2", "--algos", "matrpo", "--seeds", "1", "--no-progress", "--out", "{tmp}/out"]
CASES: list[tuple[str, list[str], str]] = [
    ("reproduce-unreachable-address", [*REPRODUCE, "--backend", "ray", "--address", UNREACHABLE],
     "no Ray cluster answers"),
    ("reproduce-malformed-address", [*REPRODUCE, "--backend", "ray", "--address", "headnode"], "HOST:PORT"),
    ("reproduce-address-port-out-of-range", [*REPRODUCE, "--backend", "ray", "--address", "127.0.0.1:70000"],
     "1..65535"),
    ("reproduce-address-without-ray-backend", [*REPRODUCE, "--address", UNREACHABLE], "--address needs --backend ray"),
    ("reproduce-unknown-backend", [*REPRODUCE, "--backend", "dask"], "invalid choice: 'dask'"),
    ("sweep-unknown-field", ["sweep", "{tmp}/unknown-field.toml", "--out", "{tmp}/out"], "max_kll: unknown field"),
    ("sweep-empty-grid", ["sweep", "{tmp}/empty-grid.toml", "--out", "{tmp}/out"], "empty grid"),
    ("sweep-low-above-high", ["sweep", "{tmp}/low-above-high.toml", "--out", "{tmp}/out"], "low > high"),
    ("sweep-unreachable-address", ["sweep", "{tmp}/good.toml", "--address", UNREACHABLE, "--out", "{tmp}/out"],
     "no Ray cluster answers"),
    ("sweep-missing-file", ["sweep", "{tmp}/nope.toml", "--out", "{tmp}/out"], "does not exist"),
]


@pytest.mark.parametrize(("argv", "says"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_the_ray_commands_name_the_problem_before_anything_starts(
    argv: list[str], says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    for name, text in SWEEPS.items():
        (tmp_path / name).write_text(text)
    port = free_port()
    code, err = cli([a.replace("{tmp}", str(tmp_path)).replace("{port}", str(port)) for a in argv], capsys)
    assert code == 2, err
    assert "error:" in err and "Traceback" not in err
    assert says.lower() in err.lower(), err
    assert not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()


def test_an_address_is_parsed_or_refused_by_name() -> None:
    assert parse_address("127.0.0.1:6379") == ("127.0.0.1", 6379)
    assert parse_address("[::1]:6379") == ("::1", 6379)
    for bad in ("", "6379", "host:", ":6379", "host:port", "host:0"):
        with pytest.raises(ClusterAddressError, match="--address"):
            parse_address(bad)


def test_a_listening_address_is_reachable_and_a_closed_one_is_not() -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        assert check_reachable(address, timeout=2.0) == ("127.0.0.1", server.getsockname()[1])
    with pytest.raises(ClusterAddressError, match="no Ray cluster answers"):
        check_reachable(f"127.0.0.1:{free_port()}", timeout=2.0)
