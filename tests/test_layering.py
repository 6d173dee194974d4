"""The arrows point one way: sim knows neither learning nor execution; learning reads datasets and
never the simulator; only execution joins them; formats (the on-disk contract) knows none of them."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "formats": {"sim", "learning", "execution", "mujoco"},
    "sim": {"learning", "execution"},
    "learning": {"sim", "execution", "mujoco", "mink", "dm_control"},
}


def imported_packages(path: Path) -> set[str]:
    """The top-level names a module imports, at any depth of its code (function-level imports too)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_against_the_arrows(package):
    offenders = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = imported_packages(path) & FORBIDDEN[package]
        if bad:
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert not offenders, f"imports against the arrows: {offenders}"


def test_the_check_sees_imports_inside_functions(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from sim.tasks import tasks\n    import execution.cli\n")
    assert imported_packages(module) == {"sim", "execution"}


def test_importing_all_of_learning_loads_no_simulator():
    modules = [f"learning.{'.'.join(p.relative_to(ROOT / 'learning').with_suffix('').parts)}"
               for p in (ROOT / "learning").rglob("*.py") if p.name != "__init__.py"]
    code = (f"import importlib, sys\nfor m in {modules!r}: importlib.import_module(m)\n"
            "print(sorted(n for n in sys.modules if n.split('.')[0] in ('sim', 'execution', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
