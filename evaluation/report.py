"""``report.md``: the evaluation's tables beside the paper's numbers, its figures and provenance.

Tables I and II put our success rates (mean ± std over training seeds, population std
as in the paper, see :mod:`evaluation.metrics`) next to the published ones (the
paper's Tables I and II, :data:`PAPER_TABLE_I` and :data:`PAPER_TABLE_II`); cells the
paper does not have read "-", cells it reports as not applicable "NA". The per-group
tables give every metric; the interaction and trajectory change sections quote the
paper's own numbers from its text. Everything is a fraction internally and printed in
percent here.
"""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from evaluation.files import write_text
from evaluation.markdown import markdown_table
from evaluation.pipeline import ALGO_ORDER, ENV_ORDER, Evaluation, GroupResult
from trainers.algorithms import ALGORITHMS, get_algorithm

Cell = tuple[float, float] | None  # (mean %, std %); None = "NA" in the paper

PAPER_TABLE_I: dict[str, dict[str, Cell]] = {
    "C2-fixed": {"matrpo": (97.88, 0.31), "iatrpo": (99.4, 0.33)},
    "C2": {"matrpo": (0.0, 0.0), "iatrpo": (94.3, 2.99)},
    "R2": {"matrpo": (36.92, 45.22), "iatrpo": (90.96, 1.43)},
    "R3": {"matrpo": (0.0, 0.0), "iatrpo": (88.02, 4.11)},
}
"""Paper Table I: success rate (%) of the final policies, 1000 episodes, 5 seeds."""

PAPER_TABLE_II: dict[str, dict[str, Cell]] = {
    "C2-fixed": {"matrpo": (97.83, 0.72), "iatrpo": (98.71, 1.29)},
    "C2": {"matrpo": None, "iatrpo": (69.22, 26.44)},
    "R2": {"matrpo": (2.18, 8.56), "iatrpo": (77.05, 9.46)},
    "R3": {"matrpo": None, "iatrpo": (68.87, 17.44)},
}
"""Paper Table II: success rate (%) of 20 mixed pairs / triples from different seeds."""

PAPER_INTERACTION = {
    "C2": "IATRPO: the top agent reaches its goal first 72.43 ± 37.19 % of the time; the trajectory change "
          "is almost equal for the two agents.",
    "R3": "IATRPO: the bottom agent always arrives first; the right and left agents take second place "
          "82.59 ± 22.84 % and 18.46 ± 22.64 %; shares of the trajectory change: bottom about 20 %, "
          "right 45 %, left 32 %.",
    "C2-fixed": "MATRPO: in every run one agent always waited for the other; IATRPO agents both sometimes "
                "compromise.",
    "R2": "IATRPO: both agents first about 50 % of the time; MATRPO less balanced, with higher variance.",
}
"""The paper's level-of-interaction and compromise findings, quoted from its text (Figures 4, 5)."""

ALGO_TITLES = {name: get_algorithm(name).title for name in ALGORITHMS}


def pct(cell: tuple[float, float] | None, digits: int = 2) -> str:
    """``mean ± std`` of a (fraction, fraction) pair in percent."""
    if cell is None or not math.isfinite(cell[0]):
        return "-"
    return f"{100 * cell[0]:.{digits}f} ± {100 * cell[1]:.{digits}f}"


def paper_cell(table: Mapping[str, Mapping[str, Cell]], env: str, algo: str) -> str:
    if env not in table or algo not in table[env]:
        return "-"
    cell = table[env][algo]
    return "NA" if cell is None else f"{cell[0]:g} ± {cell[1]:g}"


def _envs_algos(evaluation: Evaluation) -> tuple[list[str], list[str]]:
    envs = list(dict.fromkeys(g.env_name for g in evaluation.groups))
    algos = list(dict.fromkeys(g.algo for g in evaluation.groups))
    envs.sort(key=lambda e: ENV_ORDER.index(e) if e in ENV_ORDER else len(ENV_ORDER))
    algos.sort(key=lambda a: ALGO_ORDER.index(a) if a in ALGO_ORDER else len(ALGO_ORDER))
    return envs, algos


def success_tables(evaluation: Evaluation) -> list[str]:
    """Tables I and II, ours beside the paper's."""
    envs, algos = _envs_algos(evaluation)
    lines: list[str] = []
    for title, paper, mixed in (
        ("Table I: success rate (%) of the final policies", PAPER_TABLE_I, False),
        ("Table II: success rate (%) of agents not trained together (mixed seeds)", PAPER_TABLE_II, True),
    ):
        header = ["Environment"]
        for algo in algos:
            name = ALGO_TITLES.get(algo, algo)
            header += [f"{name} (ours)", f"{name} (paper)"]
        rows = []
        for env in envs:
            row = [env]
            for algo in algos:
                group = evaluation.group(env, algo)
                row.append(_ours(group, mixed))
                row.append(paper_cell(paper, env, algo))
            rows.append(row)
        lines += [f"### {title}", "", *markdown_table(header, rows), ""]
    lines.append("Ours: mean ± std over training seeds (seeds; mixed: teams) of the success rate over "
                 f"{evaluation.episodes} seeded evaluation episodes. Paper: 5 seeds, 1000 episodes, 20 teams.")
    return lines


def _ours(group: GroupResult | None, mixed: bool) -> str:
    if group is None:
        return "-"
    if not mixed:
        return f"{pct(group.success())} ({len(group.runs)})"
    cell = group.mixed_success()
    if cell is None:
        return f"- ({group.mixed_note or 'not run'})"
    return f"{pct(cell)} ({len(group.mixed)})"


def differences(evaluation: Evaluation) -> list[str]:
    """One line per cell the paper reports: ours minus the paper's, in points."""
    lines = []
    for paper, mixed, name in ((PAPER_TABLE_I, False, "Table I"), (PAPER_TABLE_II, True, "Table II")):
        for g in evaluation.groups:
            cell = paper.get(g.env_name, {}).get(g.algo)
            ours = g.mixed_success() if mixed else g.success()
            if cell is None or ours is None or not math.isfinite(ours[0]):
                continue
            delta = 100 * ours[0] - cell[0]
            spread = "smaller" if 100 * ours[1] < cell[1] else "larger" if 100 * ours[1] > cell[1] else "the same"
            lines.append(f"- {name}, {g.env_name} {ALGO_TITLES.get(g.algo, g.algo)}: {pct(ours)} vs "
                         f"{cell[0]:g} ± {cell[1]:g} ({delta:+.2f} points; spread across seeds {spread})")
    return lines


def detail_tables(evaluation: Evaluation) -> list[str]:
    """Episode-level and per-agent metrics, mean ± std over seeds."""
    episode_rows, agent_rows = [], []
    for g in evaluation.groups:
        s = g.summary()
        episode_rows.append([
            g.env_name, g.algo, str(len(g.runs)), pct(s["success"]), pct(s["collision_course_any"]),
            pct(s["collision_agent_any"]), pct(s["timeout_any"]),
            f"{s['episode_length'][0]:.1f} ± {s['episode_length'][1]:.1f}",
        ])
        places = g.place_summary()
        for a, name in enumerate(g.agent_names):
            second = pct(tuple(places[a, 1])) if len(g.agent_names) > 2 else "-"  # type: ignore[arg-type]
            step = s[f"reach_step/{name}"]
            agent_rows.append([
                g.env_name, g.algo, name, pct(s[f"reached/{name}"]), pct(s[f"collision_course/{name}"]),
                pct(s[f"collision_agent/{name}"]), pct(s[f"timeout/{name}"]), pct(tuple(places[a, 0])),  # type: ignore[arg-type]
                second, "-" if not math.isfinite(step[0]) else f"{step[0]:.1f} ± {step[1]:.1f}",
            ])
    return [
        "### Episodes", "",
        *markdown_table(["env", "algo", "seeds", "success", "course collision", "agent collision", "time-out",
                 "episode length (steps)"], episode_rows),
        "",
        "### Agents", "",
        *markdown_table(["env", "algo", "agent", "reached", "hit course", "hit agent", "time-out", "first to arrive",
                 "second to arrive", "reach step"], agent_rows),
        "",
        "Episodes: share of episodes in which any agent collided with the course, with another agent, or was "
        "still going at the time limit (these overlap). "
        "An agent's outcomes (reached, hit course, hit agent, time-out) are exclusive. First / second to arrive: "
        "share of the episodes in which at least one agent reached its goal; agents arriving on the same step "
        "share the place equally.",
    ]


def interaction_section(evaluation: Evaluation) -> list[str]:
    """Trajectory change (IATRPO) and the paper's interaction findings."""
    lines = []
    rows = []
    for g in evaluation.groups:
        fs = g.frechet_summary()
        for name in g.agent_names if fs else ():
            d = fs["distance"][name]
            rows.append([g.env_name, g.algo, name, f"{d[0]:.3f} ± {d[1]:.3f}", pct(fs["share"][name], 1)])
    if rows:
        lines += [
            "### Trajectory change (compromise)", "",
            *markdown_table(["env", "algo", "agent", "mean Fréchet distance SA-only vs full", "share of the change"],
                            rows),
            "",
            f"Each episode is replayed with the SA modules alone ({evaluation.sa_world} world) from the same start "
            "and noise; the share is an agent's mean distance over the sum of all agents' means, mean ± std over "
            "seeds.",
            "",
        ]
    quotes = [f"- {env}: {text}" for env, text in PAPER_INTERACTION.items()
              if any(g.env_name == env for g in evaluation.groups)]
    if quotes:
        lines += ["### The paper's interaction findings (for comparison)", "", *quotes, ""]
    return lines


def figure_section(figures: Sequence[Path], root: Path) -> list[str]:
    lines = ["## Figures", ""]
    for png in (p for p in figures if p.suffix in (".png", ".gif")):
        rel = os.path.relpath(png, root)
        data = png.with_suffix(".csv")
        link = f" ([data]({os.path.relpath(data, root)}))" if data.is_file() else ""
        lines += [f"**{png.stem}**{link}", "", f"![{png.stem}]({rel})", ""]
    return lines


def environment_info() -> dict[str, str]:
    """Machine and library versions for the provenance block."""
    info = {"python": platform.python_version(), "platform": platform.platform(), "cpus": str(os.cpu_count())}
    for module in ("numpy", "torch", "matplotlib"):
        try:
            info[module] = __import__(module).__version__
        except ImportError:  # pragma: no cover
            info[module] = "not installed"
    return info


def render_report(
    evaluation: Evaluation,
    root: Path,
    *,
    title: str = "Evaluation report",
    figures: Sequence[Path] = (),
    tables: Sequence[Path] = (),
    provenance: Mapping[str, Any] | None = None,
    notes: Sequence[str] = (),
) -> str:
    """The markdown text of ``report.md`` (links relative to ``root``)."""
    lines = [f"# {title}", ""]
    if notes:
        lines += [*notes, ""]
    lines += ["## Success rates", "", *success_tables(evaluation), ""]
    diff = differences(evaluation)
    if diff:
        lines += ["### Ours against the paper", "", *diff, ""]
    lines += ["## Details", "", *detail_tables(evaluation), "", *interaction_section(evaluation)]
    if figures:
        lines += figure_section(figures, root)
    if tables:
        lines += ["## Data", ""]
        lines += [f"- [{p.name}]({os.path.relpath(p, root)})" for p in tables]
        lines.append("")
    prov = {**(provenance or {}), "evaluation episodes": evaluation.episodes, "evaluation seed": evaluation.seed,
            "evaluation wall time": f"{evaluation.wall_time:.1f} s", **environment_info()}
    lines += ["## Provenance", ""]
    for key, value in prov.items():
        text = f"`{value}`" if key == "command" else str(value)
        lines.append(f"- {key}: {text}")
    return "\n".join(lines) + "\n"


def write_report(evaluation: Evaluation, path: Path, **kwargs: Any) -> Path:
    """Render and atomically write ``report.md`` at ``path``."""
    return write_text(path, render_report(evaluation, path.parent, **kwargs))
