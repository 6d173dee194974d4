"""The arrows point one way.

Between packages: sim knows neither learning nor execution; learning reads datasets and never the
simulator; only execution joins them; formats (the on-disk contract) and parallel (executors and
output locks) know none of them. Inside learning: the core (intervals, the ITBN, datasets,
configuration files) <- perception <- segmentation <- policies <- training and evaluation. Across the whole
project no two modules import each other, directly or through others, at any depth of their code
(function-level imports too), counting the modules the policy registry loads by name.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from execution.reproduce.code import module_imports, snapshot

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("formats", "parallel", "sim", "learning", "execution")
FORBIDDEN = {
    "formats": {"parallel", "sim", "learning", "execution", "mujoco"},
    "parallel": {"sim", "learning", "execution", "mujoco"},
    "sim": {"learning", "execution"},
    "learning": {"sim", "execution", "mujoco", "mink", "dm_control"},
}
# The layers inside learning/, lowest first; a module imports from its own layer or the ones below.
LEARNING_LAYERS = ("core", "perception", "segmentation", "policies", "application")
APPLICATION = {"learning.train", "learning.evaluate"}


def imported_packages(path: Path) -> set[str]:
    """The top-level names a module imports, at any depth of its code (function-level imports too)."""
    return {name.split(".")[0] for name in imported_modules(path)}


def imported_modules(path: Path) -> set[str]:
    """The dotted names a module imports (``from a.b import c`` gives ``a.b`` and ``a.b.c``), by the
    same AST walk that decides which code a reproduce stage runs."""
    return module_imports(path.read_text(), str(path))


def registry_targets() -> set[str]:
    """The modules :data:`learning.policies.factory.POLICY_CLASSES` names (imported on first use)."""
    source = (ROOT / "learning" / "policies" / "factory.py").read_text()
    return {target.split(":")[0] for target in re.findall(r"\"(learning\.[\w.]+:\w+)\"", source)}


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports, as the reproduce stages' code reach reads them, with
    the policy registry's modules as the factory's imports."""
    graph = {name: set(imported) for name, imported in snapshot(ROOT).imports.items()}
    graph["learning.policies.factory"] |= registry_targets()
    return graph


def learning_layer(module: str) -> str:
    if module in APPLICATION:
        return "application"
    if module.startswith("learning.policies"):
        return "policies"
    if module.startswith("learning.perception"):
        return "perception"
    if module.startswith("learning.segmentation"):
        return "segmentation"
    return "core"


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for child in sorted(graph.get(node, ())):
            if child not in index:
                visit(child)
                low[node] = min(low[node], low[child])
            elif child in on_stack:
                low[node] = min(low[node], index[child])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_against_the_arrows(package):
    offenders = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = imported_packages(path) & FORBIDDEN[package]
        if bad:
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert not offenders, f"imports against the arrows: {offenders}"


def test_inside_learning_core_perception_and_policies_point_one_way():
    graph = import_graph()
    offenders = []
    for module, imported in sorted(graph.items()):
        if not module.startswith("learning"):
            continue
        rank = LEARNING_LAYERS.index(learning_layer(module))
        for target in sorted(imported):
            if target.startswith("learning") and LEARNING_LAYERS.index(learning_layer(target)) > rank:
                offenders.append(f"{module} ({learning_layer(module)}) imports {target} ({learning_layer(target)})")
    assert not offenders, "\n".join(offenders)


def test_the_policy_registry_names_modules_of_the_policies_layer():
    targets = registry_targets()
    modules = snapshot(ROOT).modules
    assert targets and all(t in modules and learning_layer(t) == "policies" for t in targets), targets


def test_no_import_loops_anywhere():
    assert cycles(import_graph()) == []


def test_the_loop_check_finds_a_loop_through_a_function_level_import(tmp_path):
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from learning.itbn_fit import fit_network\n")
    assert "learning.itbn_fit" in imported_modules(module)


def test_the_check_sees_imports_inside_functions(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from sim.tasks import tasks\n    import execution.cli\n")
    assert imported_packages(module) == {"sim", "execution"}


def test_no_task_name_branch_outside_the_task_packages():
    """Code outside a task's own package never compares against a task's name: what differs by task
    comes from the task's definition (sim/tasks, execution/tasks). The papers' reproduction
    (execution/reproduce) runs each paper's experiments on the paper's task by design."""
    tasks = "|".join(p.name for p in (ROOT / "sim" / "tasks").iterdir() if (p / "__init__.py").is_file())
    branch = re.compile(rf"""[!=]=\s*["']({tasks})["']|["']({tasks})["']\s*[!=]=""")
    exempt = ("sim/tasks/", "execution/tasks/", "execution/reproduce/")
    hits = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            relative = str(path.relative_to(ROOT))
            if relative.startswith(exempt):
                continue
            hits += [f"{relative}:{n}: {line.strip()}" for n, line in enumerate(path.read_text().splitlines(), 1)
                     if branch.search(line)]
    assert tasks and not hits, "\n".join(hits)


def test_importing_all_of_learning_loads_no_simulator():
    modules = [f"learning.{'.'.join(p.relative_to(ROOT / 'learning').with_suffix('').parts)}"
               for p in (ROOT / "learning").rglob("*.py") if p.name != "__init__.py"]
    code = (f"import importlib, sys\nfor m in {modules!r}: importlib.import_module(m)\n"
            "print(sorted(n for n in sys.modules if n.split('.')[0] in ('sim', 'execution', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
