"""The package dependency graph, read from the source with ``ast``: acyclic and layered.

Every ``import`` and ``from ... import`` of the project's packages counts, lazy ones inside
functions included. The nodes are the top-level packages. The layers, bottom up: the core
(``simcore``); the domains and hosts; the trainer; the evaluation layer, which reads only
the trainer's torch-free algorithm registry and run-folder format; the application
(``iamarl``), which nothing imports.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("simcore", "lanechange", "robotnav", "sumo_scenarios", "trainers", "evaluation", "iamarl")
TORCH_FREE_TRAINER_MODULES = ("trainers.algorithms", "trainers.runfolder", "trainers.config", "trainers.model_spec",
                              "trainers.partner_records")
HOSTS = ("lanechange", "robotnav", "sumo_scenarios")


def node_of(module: str) -> str | None:
    """The graph node of a dotted module name, or None for a module outside the project."""
    top = module.split(".")[0]
    return top if top in PACKAGES else None


def imported_modules(tree: ast.AST, module: str) -> set[str]:
    """Absolute names of the modules ``tree`` (the source of ``module``) imports."""
    found: set[str] = set()
    for item in ast.walk(tree):
        if isinstance(item, ast.Import):
            found.update(alias.name for alias in item.names)
        elif isinstance(item, ast.ImportFrom):
            if item.level:  # relative: resolve against the importing module's package
                base = module.split(".")[: -item.level]
                name = ".".join([*base, item.module] if item.module else base)
            else:
                name = item.module or ""
            found.add(name)
            found.update(f"{name}.{alias.name}" for alias in item.names)
    return found


def import_graph(root: Path = ROOT) -> dict[str, dict[str, list[str]]]:
    """``{node: {imported node: [importing files]}}`` over every module of :data:`PACKAGES`."""
    graph: dict[str, dict[str, list[str]]] = {n: {} for n in PACKAGES}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root)
            module = ".".join(rel.with_suffix("").parts).removesuffix(".__init__")
            source = node_of(module)
            assert source is not None
            for name in imported_modules(ast.parse(path.read_text(encoding="utf-8"), str(rel)), module):
                target = node_of(name)
                if target is not None and target != source:
                    graph[source].setdefault(target, []).append(str(rel))
    return graph


def find_cycle(graph: dict[str, dict[str, list[str]]]) -> list[str] | None:
    """One cycle of ``graph`` as a node path (first node repeated at the end), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


GRAPH = import_graph()


def test_the_parser_sees_lazy_and_relative_imports() -> None:
    source = "def f():\n    from trainers.policy import load_run\nfrom . import sibling\nimport simcore.config\n"
    tree = ast.parse(source)
    assert imported_modules(tree, "evaluation.films") == {
        "trainers.policy", "trainers.policy.load_run", "evaluation", "evaluation.sibling", "simcore.config"}


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b": []}, "b": {"c": []}, "c": {"a": []}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b": []}, "b": {}, "c": {"a": []}}) is None


def test_the_package_graph_is_acyclic() -> None:
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or []) + f"\nedges: {GRAPH}"


def test_the_core_imports_no_other_project_package() -> None:
    assert GRAPH["simcore"] == {}


@pytest.mark.parametrize("host", HOSTS)
def test_hosts_import_neither_trainer_nor_evaluation_nor_application(host: str) -> None:
    assert not set(GRAPH[host]) & {"trainers", "evaluation", "iamarl"}, GRAPH[host]


def test_the_trainer_imports_neither_the_evaluation_nor_the_application() -> None:
    assert not set(GRAPH["trainers"]) & {"evaluation", "iamarl"}, GRAPH["trainers"]


def test_the_evaluation_reads_only_the_trainers_torch_free_modules() -> None:
    assert set(GRAPH["evaluation"]) <= {"simcore", "sumo_scenarios", "lanechange", "robotnav", "trainers"}
    for path in sorted((ROOT / "evaluation").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        names = imported_modules(ast.parse(path.read_text(encoding="utf-8")), module)
        trainer = {n for n in names if n.startswith("trainers")}
        assert all(n.startswith(TORCH_FREE_TRAINER_MODULES) for n in trainer), (path, trainer)


def test_nothing_imports_the_application() -> None:
    importers = [node for node, edges in GRAPH.items() if "iamarl" in edges]
    assert importers == []


def test_the_torch_free_trainer_modules_import_no_torch() -> None:
    for module in TORCH_FREE_TRAINER_MODULES:
        path = ROOT.joinpath(*module.split(".")).with_suffix(".py")
        names = imported_modules(ast.parse(path.read_text(encoding="utf-8")), module)
        assert not {n for n in names if n == "torch" or n.startswith("torch.")}, (module, names)
