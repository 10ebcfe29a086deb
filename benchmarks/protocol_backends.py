"""A small protocol on both backends of ``iamarl reproduce``: the local process pool and Ray (a local instance).

Command::

    nice .venv/bin/python benchmarks/protocol_backends.py [--out DIR] [--seeds 2] [--iterations 10]

It runs the same ``iamarl reproduce`` on ``--backend local`` and ``--backend ray`` in the
order local, ray, ray, local (``--rounds 2``; the shared machine's load drifts, so each
backend gets an early and a late slot)
(``--envs R2 --algos iatrpo --seeds 2 --set stage1_iterations=N --set stage2_iterations=N``,
100 evaluation episodes, one mixed team, no GIFs, ``--jobs 2``), each from a fresh process,
prints every wall time, each backend's mean and the ratio of the means, and checks that the two sets of run folders are
the same bits: every ``metrics.csv`` without its timing columns and every model file
(``final/model.pt`` and ``stage1/final/model.pt``). As root with ``unshare`` it runs both
inside a network namespace of their own with only ``lo`` up, so that the local Ray
instance talks over 127.0.0.1 only. Writes ``benchmarks/results/protocol_backends.json``.

The machine is shared: quote ``uptime`` (printed) beside the numbers.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simcore.atomic import atomic_write_text  # noqa: E402
from trainers.runfolder import TIMING_COLUMNS  # noqa: E402


def reproduce(out: Path, backend: str, seeds: int, iterations: int) -> float:
    cmd = [sys.executable, "-m", "iamarl", "reproduce", "--backend", backend, "--out", str(out), "--envs", "R2",
           "--algos", "iatrpo", "--seeds", str(seeds), "--jobs", "2", "--episodes", "100", "--mixed-teams", "1",
           "--no-gifs", "--no-progress", "--set", f"stage1_iterations={iterations}",
           "--set", f"stage2_iterations={iterations}", "--set", "tensorboard=false"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
    tic = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    seconds = time.perf_counter() - tic
    if proc.returncode != 0:
        raise SystemExit(f"reproduce --backend {backend} failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    return seconds


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


def same_bits(a: Path, b: Path) -> dict[str, Any]:
    """Compare the run folders below ``a/runs`` and ``b/runs``: metrics without timing, model bytes."""
    runs = sorted(p.name for p in (a / "runs").iterdir())
    checked, differ = 0, []
    for name in runs:
        if _rows(a / "runs" / name / "metrics.csv") != _rows(b / "runs" / name / "metrics.csv"):
            differ.append(f"{name}/metrics.csv")
        checked += 1
        for model in sorted((a / "runs" / name).rglob("final/model.pt")):
            rel = model.relative_to(a / "runs")
            if model.read_bytes() != (b / "runs" / rel).read_bytes():
                differ.append(str(rel))
            checked += 1
    return {"runs": runs, "files_compared": checked, "differ": differ}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=None, help="work folder (default: a temporary one)")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=10, help="stage 1 and stage 2 iterations each")
    parser.add_argument("--rounds", type=int, default=2, help="pairs of runs, ABBA order (default 2)")
    parser.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not args.inside and os.geteuid() == 0 and shutil.which("unshare"):
        argv = [a for a in sys.argv[1:]]
        os.execvp("unshare", ["unshare", "--net", "--pid", "--fork", "--kill-child", "--mount-proc",
                              sys.executable, __file__, *argv, "--inside"])
    if args.inside:
        subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    uptime = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    print(f"uptime before: {uptime}")
    work = args.out or Path(tempfile.mkdtemp(prefix="protocol-backends-"))
    times: dict[str, list[float]] = {"local": [], "ray": []}
    order = [b for k in range(args.rounds) for b in (("local", "ray") if k % 2 == 0 else ("ray", "local"))]
    for k, backend in enumerate(order):
        seconds = reproduce(work / f"{backend}-{k}", backend, args.seeds, args.iterations)
        times[backend].append(seconds)
        print(f"{backend}: {seconds:.1f} s")
    local, ray = (sum(times[b]) / len(times[b]) for b in ("local", "ray"))
    print(f"mean: local pool {local:.1f} s, Ray (local instance) {ray:.1f} s")
    bits = same_bits(work / "local-0", work / "ray-1")
    uptime_after = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    result = {"command": "benchmarks/protocol_backends.py " + " ".join(a for a in sys.argv[1:] if a != "--inside"),
              "protocol": f"R2 iatrpo, {args.seeds} seeds, {args.iterations} + {args.iterations} iterations, "
                          "100 episodes, 1 mixed team, --jobs 2",
              "network namespace": bool(args.inside), "order": order,
              "local_s": [round(t, 1) for t in times["local"]], "ray_s": [round(t, 1) for t in times["ray"]],
              "local_mean_s": round(local, 1), "ray_mean_s": round(ray, 1),
              "ratio_ray_over_local": round(ray / local, 3), "bit_identical": not bits["differ"], **bits,
              "uptime_before": uptime, "uptime_after": uptime_after}
    print(f"ratio of the means Ray / local: {ray / local:.2f}")
    print(f"bit-identical: {not bits['differ']} ({bits['files_compared']} files over {len(bits['runs'])} runs)"
          + (f"; differ: {bits['differ']}" if bits["differ"] else ""))
    print(f"uptime after: {uptime_after}")
    path = ROOT / "benchmarks" / "results" / "protocol_backends.json"
    atomic_write_text(path, json.dumps(result, indent=1) + "\n")
    print(f"-> {path}")


if __name__ == "__main__":
    main()
