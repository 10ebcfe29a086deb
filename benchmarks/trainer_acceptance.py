"""IATRPO acceptance: train one seed with the tuned config, time it, evaluate 1000 episodes, plot curves.

    nice .venv/bin/python benchmarks/trainer_acceptance.py --env C2-fixed [--seed 0] [--run-dir DIR]
    nice .venv/bin/python benchmarks/trainer_acceptance.py --env R2

Trains ``iamarl train --env ENV --algo iatrpo`` (both stages,
``trainers/configs/ENV-iatrpo.toml``), reports the training wall time (a finished run
folder is only evaluated again), then the success rate of the final policies over 1000
seeded evaluation episodes (deterministic mean actions, and stochastic for comparison)
with :func:`iamarl.quick_eval.quick_success`, and writes ``curves.png`` (success rate
and per-agent mean episode length against iteration, both stages) into the run folder
plus ``benchmarks/results/trainer_acceptance_<env>.json`` (``..._<env>_s<seed>.json`` for
seeds other than 0).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

from iamarl.quick_eval import quick_success
from simcore.atomic import atomic_write_text
from trainers.api import resolve_config, train

RESULTS = Path(__file__).resolve().parent / "results"


def plot_curves(metrics_csv: Path, out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with metrics_csv.open(newline="") as f:
        rows = list(csv.DictReader(f))
    it = [int(r["iteration"]) for r in rows]
    agents = [c[len("ep_len_"):] for c in rows[0] if c.startswith("ep_len_")]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(it, [float(r["success_rate"] or "nan") for r in rows], lw=1)
    ax1.set_ylabel("success rate (training episodes)")
    for a in agents:
        ax2.plot(it, [float(r[f"ep_len_{a}"] or "nan") for r in rows], lw=1, label=a)
    stage2 = [i for i, r in zip(it, rows, strict=True) if r["stage"] == "2"]
    for ax in (ax1, ax2):
        if stage2:
            ax.axvline(stage2[0], color="k", ls=":", lw=1)
        ax.grid(alpha=0.3)
    ax2.set_ylabel("mean episode length per agent")
    ax2.set_xlabel("iteration (dotted: start of stage 2)")
    ax2.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True, choices=["C2-fixed", "C2", "R2", "R3"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--run-dir", type=Path)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    from trainers.config import parse_overrides

    overrides = parse_overrides(args.overrides)
    run_dir = args.run_dir or Path("runs") / f"acceptance-{args.env}-iatrpo-s{args.seed}"
    cfg = resolve_config(args.env, "iatrpo", args.seed, overrides)
    trained_before = (run_dir / "DONE").is_file()  # then only evaluate it again
    start = time.perf_counter()
    train(args.env, "iatrpo", args.seed, run_dir, overrides or None, progress=False)
    wall = None if trained_before else round(time.perf_counter() - start, 1)
    det = quick_success(run_dir, args.episodes, deterministic=True)
    sto = quick_success(run_dir, args.episodes, deterministic=False)
    sa = quick_success(run_dir, args.episodes, deterministic=True, sa_only=True)
    with (run_dir / "metrics.csv").open(newline="") as f:
        metrics_wall = float(list(csv.DictReader(f))[-1]["wall_time"])
    plot_curves(run_dir / "metrics.csv", run_dir / "curves.png", f"IATRPO on {args.env}, seed {args.seed}")
    result = {
        "env": args.env, "seed": args.seed, "run_dir": str(run_dir),
        "train_call_wall_s (null: trained by an earlier call)": wall,
        "train_wall_s (metrics wall_time: rollouts + updates, both stages)": round(metrics_wall, 1),
        "stage1_iterations": cfg.stage1_iterations, "stage2_iterations": cfg.stage2_iterations,
        "num_envs": cfg.num_envs, "rollout_steps": cfg.rollout_steps,
        "deterministic": det, "stochastic": sto, "sa_only_deterministic": sa, "episodes": args.episodes,
    }
    RESULTS.mkdir(exist_ok=True)
    stem = f"trainer_acceptance_{args.env}" + (f"_s{args.seed}" if args.seed else "")
    atomic_write_text(RESULTS / f"{stem}.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
