"""The full 60-run protocol timed end to end, per backend, and drawn as a timeline.

Two subcommands::

    python benchmarks/protocol_timing.py run --backend local --out /tmp/protocol-local
    python benchmarks/protocol_timing.py run --backend ray --out /tmp/protocol-ray
    python benchmarks/protocol_timing.py figure --log local=/tmp/protocol-local.log \\
        --log ray=/tmp/protocol-ray.log --out results/protocol-timing

``run`` starts ``iamarl reproduce --out OUT --jobs 2 --backend B`` (the whole protocol: 4
envs x 3 algorithms x 5 seeds with the tuned configs, 1000 evaluation episodes per run,
20 mixed teams per group, figures and GIFs) and writes ``OUT.log``: every line the command
prints, prefixed with the Unix time it arrived, plus ``uptime`` every 60 s (lines
``<time> uptime: ...``), and ``OUT.json`` with the wall time and the load before and after.
Run it on an otherwise idle machine: two jobs fill two cores, so anything else slows it.

``figure`` reads such logs and writes, into ``--out``: ``timeline.png`` (one row per
worker slot, a bar per training run from its start to its end, coloured by env, shaded by
algorithm; the
evaluation and report phase after it; one panel per backend), ``runs.csv`` (per backend
and run: start and end in seconds from the command's start, and the run's own training
seconds), and ``timing.json`` (per backend: total, training and evaluation wall time, the
summed run seconds, the slot utilisation and the load samples).

With ``--whole "LABEL=PART;PART;..."`` (labels of ``--log``; repeatable) the parts of a
protocol measured in parts are also joined back to back into one timeline each
(``whole_protocol.png`` and an entry in ``timing.json``): the whole protocol as one command
would run it, except that each part's tail (one slot idle while the other finishes the part's
last run) stays in.

A run's start is its end (the log line ``[k/N] trained ENV/ALGO seed S in X s``) minus
its X seconds; the slots are assigned greedily in start order (the first free one), which
is how both backends' pools hand out work.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import re
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simcore.atomic import atomic_write_text  # noqa: E402

TRAINED = re.compile(r"\[(\d+)/(\d+)\] (trained|failed) (\S+)/(\S+) seed (\d+) in (\d+) s")
COLOURS = {"C2-fixed": "tab:green", "C2": "tab:blue", "R2": "tab:orange", "R3": "tab:red"}
SHADES = {"iatrpo": 1.0, "matrpo": 0.65, "independent": 0.4}
"""A bar's opacity by algorithm (the colour is the env's)."""


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()


def run(backend: str, out: Path, jobs: int, extra: list[str]) -> None:
    """Time ``iamarl reproduce`` on ``backend`` into ``out``; the log and summary go beside it."""
    log_path, summary_path = out.with_suffix(".log"), out.with_suffix(".json")
    cmd = [sys.executable, "-m", "iamarl", "reproduce", "--out", str(out), "--jobs", str(jobs),
           "--backend", backend, *extra]
    before = uptime()
    start = time.time()
    done = threading.Event()
    with log_path.open("w") as log:
        lock = threading.Lock()

        def sample() -> None:
            while not done.wait(60.0):
                with lock:
                    log.write(f"{time.time():.3f} uptime: {uptime()}\n")
                    log.flush()

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        assert proc.stdout is not None
        for line in proc.stdout:
            with lock:
                log.write(f"{time.time():.3f} {line}")
                log.flush()
        code = proc.wait()
        done.set()
    end = time.time()
    summary = {"command": " ".join(cmd), "backend": backend, "exit_code": code, "wall_s": round(end - start, 1),
               "uptime_before": before, "uptime_after": uptime()}
    atomic_write_text(summary_path, json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    if code:
        raise SystemExit(code)


@dataclass
class RunSpan:
    env: str
    algo: str
    seed: int
    start: float
    end: float
    seconds: float
    failed: bool
    slot: int = -1


@dataclass
class Timeline:
    label: str
    start: float
    end: float
    runs: list[RunSpan]
    loads: list[tuple[float, float]]  # (seconds from start, 1-minute load average)
    evaluations: list[tuple[float, float]]  # the evaluation and report phases (from, to)

    @property
    def evaluation_s(self) -> float:
        return sum(b - a for a, b in self.evaluations)


def parse_log(label: str, path: Path) -> Timeline:
    """The runs, phases and load samples of one ``run`` log (see the module docstring)."""
    lines = [line.rstrip("\n").split(" ", 1) for line in path.read_text().splitlines() if " " in line]
    stamped = [(float(t), text) for t, text in lines]
    if not stamped:
        raise SystemExit(f"{path}: no timestamped lines")
    start = stamped[0][0]
    runs, loads = [], []
    train_end = end = stamped[-1][0]
    for t, text in stamped:
        match = TRAINED.search(text)
        if match:
            seconds = float(match.group(7))
            runs.append(RunSpan(match.group(4), match.group(5), int(match.group(6)), t - start - seconds, t - start,
                                seconds, match.group(3) == "failed"))
        elif text.startswith("evaluating ") and " runs (" in text:
            train_end = t
        elif text.startswith("uptime:"):
            loads.append((t - start, float(text.split("load average:")[1].split(",")[0])))
        elif text.startswith("report: "):
            end = t
    free: list[float] = []
    for span in sorted(runs, key=lambda r: r.start):
        slot = next((k for k, busy_until in enumerate(free) if busy_until <= span.start + 1.0), len(free))
        if slot == len(free):
            free.append(0.0)
        free[slot] = span.end
        span.slot = slot
    return Timeline(label, start, end - start, runs, loads, [(train_end - start, end - start)])


def concatenate(label: str, parts: list[Timeline]) -> Timeline:
    """The parts run back to back, as one command running them all would (each part's runs, loads and
    evaluation shifted by the parts before it): the whole protocol measured in parts."""
    runs, loads, evaluations, offset = [], [], [], 0.0
    for part in parts:
        runs += [dataclasses.replace(r, start=r.start + offset, end=r.end + offset) for r in part.runs]
        loads += [(t + offset, v) for t, v in part.loads]
        evaluations += [(a + offset, b + offset) for a, b in part.evaluations]
        offset += part.end
    return Timeline(label, 0.0, offset, runs, loads, evaluations)


def summary(timeline: Timeline) -> dict[str, Any]:
    slots = max((r.slot for r in timeline.runs), default=-1) + 1
    busy = sum(r.seconds for r in timeline.runs)
    per_env: dict[str, float] = {}
    for r in timeline.runs:
        per_env[f"{r.env}/{r.algo}"] = per_env.get(f"{r.env}/{r.algo}", 0.0) + r.seconds
    return {
        "runs": len(timeline.runs), "failed": sum(r.failed for r in timeline.runs), "slots": slots,
        "total_s": round(timeline.end, 1), "training_s": round(timeline.end - timeline.evaluation_s, 1),
        "evaluation_and_report_s": round(timeline.evaluation_s, 1),
        "last_run_end_s": round(max((r.end for r in timeline.runs), default=0.0), 1),
        "summed_run_s": round(busy, 1),
        "slot_utilisation_in_training": round(busy / (slots * (timeline.end - timeline.evaluation_s)), 3)
        if slots else 0.0,
        "run_s_by_env_algo": {k: round(v, 1) for k, v in sorted(per_env.items())},
        "load_1min_mean": round(sum(v for _, v in timeline.loads) / len(timeline.loads), 2) if timeline.loads else None,
        "load_1min_max": max((v for _, v in timeline.loads), default=None),
    }


def figure(timelines: list[Timeline], out: Path, name: str = "timeline.png") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(len(timelines), 1, figsize=(11, 1.6 + 1.3 * len(timelines)), squeeze=False,
                             sharex=True)
    for ax, tl in zip(axes[:, 0], timelines, strict=True):
        for r in tl.runs:
            ax.barh(r.slot, (r.end - r.start) / 60, left=r.start / 60, height=0.8, color=COLOURS.get(r.env, "grey"),
                    alpha=SHADES.get(r.algo, 1.0), edgecolor="white", linewidth=0.5, hatch="//" if r.failed else None)
        slots = max((r.slot for r in tl.runs), default=0) + 1
        for a, b in tl.evaluations:
            ax.barh(slots, (b - a) / 60, left=a / 60, height=0.8, color="tab:gray")
        ax.set_yticks(range(slots + 1), [f"slot {k}" for k in range(slots)] + ["evaluation"])
        ax.set_title(f"{tl.label}: {tl.end / 60:.0f} min in all ({(tl.end - tl.evaluation_s) / 60:.0f} training, "
                     f"{tl.evaluation_s / 60:.0f} evaluation and report)", fontsize=10)
        ax.invert_yaxis()
    axes[-1, 0].set_xlabel("minutes since the command started")
    handles = [Patch(color=c, label=e) for e, c in COLOURS.items()] + [Patch(color="tab:gray", label="evaluation")]
    handles += [Patch(color="black", alpha=a, label=algo) for algo, a in SHADES.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(out / name, dpi=110)
    plt.close(fig)


def write_tables(timelines: list[Timeline], wholes: list[Timeline], out: Path) -> dict[str, Any]:
    """``runs.csv`` (every run of the measured parts) and ``timing.json`` (their summaries, and the
    wholes'); returns the summaries."""
    rows = [[tl.label, r.env, r.algo, r.seed, round(r.start, 1), round(r.end, 1), r.seconds, r.slot, int(r.failed)]
            for tl in timelines for r in sorted(tl.runs, key=lambda r: r.start)]
    with (out / "runs.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["backend", "env", "algo", "seed", "start_s", "end_s", "run_s", "slot", "failed"])
        writer.writerows(rows)
    summaries = {tl.label: summary(tl) for tl in [*timelines, *wholes]}
    atomic_write_text(out / "timing.json", json.dumps(summaries, indent=1) + "\n")
    return summaries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="time iamarl reproduce on one backend")
    p_run.add_argument("--backend", choices=("local", "ray"), required=True)
    p_run.add_argument("--out", type=Path, required=True, help="the protocol's report folder (OUT.log beside it)")
    p_run.add_argument("--jobs", type=int, default=2)
    p_run.add_argument("extra", nargs="*", help="more iamarl reproduce arguments (after --)")
    p_fig = sub.add_parser("figure", help="draw the timeline of one or more run logs")
    p_fig.add_argument("--log", action="append", required=True, metavar="LABEL=PATH")
    p_fig.add_argument("--whole", action="append", default=[], metavar="LABEL=PART;PART;...",
                       help="also the parts (labels of --log) run back to back as one protocol: whole_protocol.png "
                            "and an entry in timing.json")
    p_fig.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.command == "run":
        run(args.backend, args.out, args.jobs, args.extra)
        return
    timelines = []
    for item in args.log:
        label, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"--log must be LABEL=PATH, got {item!r}")
        timelines.append(parse_log(label, Path(path)))
    by_label = {tl.label: tl for tl in timelines}
    wholes = []
    for item in args.whole:
        label, sep, names = item.partition("=")
        unknown = [n for n in names.split(";") if n not in by_label]
        if not sep or unknown:
            raise SystemExit(f"--whole must be LABEL=PART;PART;... of --log labels, got {item!r} (unknown: {unknown}; "
                             f"labels: {sorted(by_label)})")
        wholes.append(concatenate(label, [by_label[n] for n in names.split(";")]))
    figure(timelines, args.out)
    if wholes:
        figure(wholes, args.out, "whole_protocol.png")
    print(json.dumps(write_tables(timelines, wholes, args.out), indent=1))


if __name__ == "__main__":
    main()
