"""The two-node loopback cluster scenario of ``test_ray_cluster.py``, run inside its own namespaces.

``python cluster_scenario.py WORKDIR`` is started by the test as
``unshare --net --pid --fork --kill-child --mount-proc``: a network namespace of its own
(only ``lo``, brought up here: every byte stays on 127.0.0.1, nothing can reach another
address) and a PID namespace of its own (``ray stop`` and the kill below see only this
scenario's processes; when this script, PID 1 there, exits, the kernel ends every process
left in it). It:

1. starts a Ray head (1 CPU, the dashboard for Ray's task records) and a worker node
   (1 CPU, ``ray start --block`` as its own process) on 127.0.0.1, ``RAY_AUTH_MODE=disabled``;
2. runs ``iamarl reproduce --backend ray --address`` on a tiny protocol (two runs, two
   evaluation groups) and SIGKILLs the worker process of one training run once it has
   passed a checkpoint (Ray re-runs the task, the run resumes);
3. runs ``iamarl sweep --address`` on a tiny sweep and, once a trial on the worker node has
   passed a checkpoint, SIGKILLs every process of the worker node (a node death); then,
   once a trial has finished and another is mid-way, SIGKILLs the sweep's driver and runs
   the same command again (the resume);
4. reads the task records (``ray.util.state.list_tasks``) and the nodes, writes
   ``WORKDIR/scenario.json`` and stops the cluster (``ray stop``).

The test asserts on ``scenario.json`` and the folders. Everything has a deadline.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

PORT = 6390
DASHBOARD = 8265
ADDRESS = f"127.0.0.1:{PORT}"
ROOT = Path(__file__).resolve().parents[3]
STEP_TIMEOUT = 300.0  # reproduce ~30 s, sweep ~60 s idle; a loaded machine (a training run beside the tests) is slower


def sh(*cmd: str, timeout: float = 60.0, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=check)


def descendants(pid: int) -> list[int]:
    """``pid`` and every process below it (from /proc: this PID namespace's own)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def wait_for_cpus(cpus: int, deadline: float) -> None:
    probe = f"import ray; ray.init(address={ADDRESS!r}, log_to_driver=False); print(ray.cluster_resources())"
    while time.monotonic() < deadline:
        out = sh(sys.executable, "-c", probe, check=False, timeout=60).stdout
        if f"'CPU': {float(cpus)}" in out:
            return
        time.sleep(1.0)
    raise TimeoutError(f"the cluster did not reach {cpus} CPUs")


def rows(run_dir: Path) -> int:
    path = run_dir / "metrics.csv"
    return max(0, len(path.read_text().splitlines()) - 1) if path.is_file() else 0


def holder_pid(run_dir: Path) -> int | None:
    try:
        note = (run_dir / ".lock").read_text().split()
    except OSError:
        return None
    return int(note[1]) if len(note) > 1 and note[0] == "pid" and note[1].isdigit() else None


def alive(pid: int | None) -> bool:
    """Whether ``pid`` runs (a killed process whose parent is gone stays a zombie of this PID 1: not alive)."""
    try:
        return pid is not None and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def kill_worker_mid_trial(sweep: subprocess.Popen[str], worker: subprocess.Popen[str], runs: Path,
                          iterations: int, deadline: float) -> dict[str, Any]:
    """SIGKILL the worker node once a trial it runs has passed its first checkpoint but not finished."""
    while time.monotonic() < deadline and sweep.poll() is None:
        node = set(descendants(worker.pid))
        for run_dir in sorted(runs.glob("t*")):
            pid = holder_pid(run_dir)
            done = rows(run_dir)
            if pid in node and 6 <= done < iterations and not (run_dir / "DONE").exists():
                for p in node:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(p, signal.SIGKILL)
                worker.wait(timeout=10)
                return {"killed_trial": run_dir.name, "rows_at_kill": done, "killed_pids": len(node)}
        time.sleep(0.05)
    return {"killed_trial": None}


def kill_task_mid_run(driver: subprocess.Popen[str], runs: Path, iterations: int, deadline: float) -> dict[str, Any]:
    """SIGKILL the worker process of the first training run that has passed a checkpoint but not finished."""
    while time.monotonic() < deadline and driver.poll() is None:
        for run_dir in sorted(runs.glob("R2-*")):
            pid = holder_pid(run_dir)
            done = rows(run_dir)
            if pid is not None and alive(pid) and 6 <= done < iterations and not (run_dir / "DONE").exists():
                os.kill(pid, signal.SIGKILL)
                return {"task_killed_run": run_dir.name, "task_killed_rows": done}
        time.sleep(0.05)
    return {"task_killed_run": None}


def kill_driver_mid_sweep(sweep: subprocess.Popen[str], runs: Path, iterations: int,
                          deadline: float) -> dict[str, Any]:
    """SIGKILL the sweep's driver once a trial is DONE and another is past its first checkpoint; then wait
    until no process holds a run folder (the killed driver's trials end with their job)."""
    while time.monotonic() < deadline and sweep.poll() is None:
        folders = sorted(runs.glob("t*"))
        done = [r.name for r in folders if (r / "DONE").exists()]
        busy = [r.name for r in folders
                if not (r / "DONE").exists() and 6 <= rows(r) < iterations and alive(holder_pid(r))]
        if done and busy:
            sweep.kill()
            sweep.communicate(timeout=30)
            while time.monotonic() < deadline:
                if not any(alive(holder_pid(r)) for r in folders):
                    break
                time.sleep(0.2)
            return {"driver_killed_with_done": done, "driver_killed_mid": busy,
                    "driver_killed_rows": {r.name: rows(r) for r in folders}}
        time.sleep(0.05)
    return {"driver_killed_with_done": None}


def task_nodes(names: tuple[str, ...]) -> list[str]:
    from ray.util.state import list_tasks

    tasks = list_tasks(address=f"http://127.0.0.1:{DASHBOARD}", limit=10000, raise_on_missing_output=False)
    return sorted({t.node_id for t in tasks if t.node_id and any(n in (t.func_or_class_name or "") for n in names)})


def node_ids() -> dict[str, list[str]]:
    from ray.util.state import list_nodes

    nodes = list_nodes(address=f"http://127.0.0.1:{DASHBOARD}", raise_on_missing_output=False)
    return {"head": [n.node_id for n in nodes if n.is_head_node],
            "workers": [n.node_id for n in nodes if not n.is_head_node]}


def main(work: Path) -> None:
    start = time.monotonic()
    result: dict[str, Any] = {}
    sh("ip", "link", "set", "lo", "up")
    result["interfaces"] = sh("ip", "-o", "link").stdout.splitlines()
    os.environ.update({"RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(ROOT),
                       "IAMARL_DEBUG": "0"})
    # the ``ray`` command beside this interpreter (a venv's bin), also when the venv is not activated
    os.environ["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    temp = f"/tmp/iamarl-ray-{os.getpid()}-{int(time.time())}"
    common = ("--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats", f"--temp-dir={temp}")
    worker: subprocess.Popen[str] | None = None
    try:
        sh("ray", "start", "--head", f"--port={PORT}", "--include-dashboard=true", "--dashboard-host=127.0.0.1",
           f"--dashboard-port={DASHBOARD}", *common, timeout=90)
        worker = subprocess.Popen(["ray", "start", f"--address={ADDRESS}", "--block", *common],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True,
                                  start_new_session=True)
        wait_for_cpus(2, time.monotonic() + 60)
        result["cluster_up_s"] = time.monotonic() - start

        tic = time.monotonic()
        repro_iterations = int(json.loads(work.joinpath("sweep.json").read_text())["reproduce_iterations"])
        repro = subprocess.Popen([sys.executable, "-m", "iamarl", "reproduce", "--backend", "ray", "--address",
                                  ADDRESS, "--out", str(work / "reproduce"), "--envs", "R2", "--algos", "matrpo",
                                  "independent", "--seeds", "1", "--episodes", "4", "--mixed-teams", "1", "--no-gifs",
                                  "--no-progress",
                                  *(f"--set={kv}" for kv in work.joinpath("reproduce.set").read_text().split())],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        result.update(kill_task_mid_run(repro, work / "reproduce" / "runs", repro_iterations,
                                        time.monotonic() + STEP_TIMEOUT))
        try:
            _, repro_err = repro.communicate(timeout=STEP_TIMEOUT)
        except subprocess.TimeoutExpired:
            repro.kill()
            _, repro_err = repro.communicate()
        save(work, result)
        result.update(reproduce_rc=repro.returncode, reproduce_err=repro_err[-3000:],
                      reproduce_s=time.monotonic() - tic,
                      reproduce_train_nodes=task_nodes(("_train_one",)),
                      reproduce_eval_nodes=task_nodes(("_evaluate_group",)))

        save(work, result)
        tic = time.monotonic()
        iterations = int(json.loads(work.joinpath("sweep.json").read_text())["iterations"])
        sweep = subprocess.Popen([sys.executable, "-m", "iamarl", "sweep", str(work / "sweep.toml"), "--address",
                                  ADDRESS, "--out", str(work / "sweep")], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        result.update(kill_worker_mid_trial(sweep, worker, work / "sweep" / "runs", iterations,
                                            time.monotonic() + STEP_TIMEOUT))
        result.update(kill_driver_mid_sweep(sweep, work / "sweep" / "runs", iterations,
                                            time.monotonic() + STEP_TIMEOUT))
        result["first_driver_rc"] = sweep.returncode
        save(work, result)
        sweep = subprocess.Popen(sweep.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            out, err = sweep.communicate(timeout=STEP_TIMEOUT)
        except subprocess.TimeoutExpired:
            sweep.kill()
            out, err = sweep.communicate()
        result.update(sweep_rc=sweep.returncode, sweep_out=out[-2000:], sweep_err=err[-6000:],
                      sweep_s=time.monotonic() - tic, sweep_nodes=task_nodes(("ImplicitFunc", "run_trial")),
                      nodes=node_ids())
    finally:
        if worker is not None and worker.poll() is None:
            worker.kill()
        stop = sh("ray", "stop", "--force", check=False, timeout=60)
        result["ray_stop_rc"] = stop.returncode
        result["total_s"] = time.monotonic() - start
        save(work, result)


def save(work: Path, result: dict[str, Any]) -> None:
    """``scenario.json`` as far as the scenario got (the test reads it; a timeout still leaves the steps done)."""
    tmp = work / "scenario.json.tmp"
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(work / "scenario.json")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
