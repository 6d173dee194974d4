"""Which code a ``tlfd reproduce`` stage runs, and its hash: a stage's figures go stale only when that changes.

A stage's function reaches project modules in two ways: the names it uses that its module imported,
and the imports in its own body (and in the same module's functions it calls). From those modules
the reach follows every import of the project's packages, at any depth of their code, transitively;
a package whose code imports by name at run time (``importlib.import_module``, ``pkgutil``: the
task and policy registries) reaches all of its modules, and a string constant that names a
``benchmarks/`` script reaches that script. A stage that reaches any module of a
top-level package also reaches that package's data files (MJCF, JSON). Over-reaching is safe (a
figure is called stale when it was not); under-reaching is not, so the rules err that way.

Hand-written: the import graph is this project's own layout, which no library knows.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import inspect
import types
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

# The packages, and the benchmarks/ scripts (stages of the speed section import them by name).
CODE_PACKAGES = ("sim", "learning", "execution", "formats", "parallel", "benchmarks")
# The files whose content makes the code version: the sources and the data the code reads (MJCF,
# skills and motions as JSON); caches and compiled files are not code.
CODE_SUFFIXES = (".py", ".xml", ".json")
DYNAMIC_IMPORTS = ("import_module(", "pkgutil")


def _module_name(relative: Path) -> str:
    parts = relative.with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def module_imports(source: str, filename: str = "<source>") -> set[str]:
    """The dotted names a module's code imports, at any depth (``from a.b import c``: ``a.b`` and ``a.b.c``)."""
    names = set()
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


@dataclass
class CodeSnapshot:
    """The project's code files as read at one moment: their hashes, and each module's imports."""

    root: Path
    files: dict[str, str]  # path relative to root -> SHA-256 of its bytes
    modules: dict[str, str] = field(default_factory=dict)  # module name -> its .py path
    imports: dict[str, set[str]] = field(default_factory=dict)  # module name -> project modules it imports
    dynamic: set[str] = field(default_factory=set)  # modules that import by name at run time
    _stage_files: dict[Callable, list[str]] = field(default_factory=dict, repr=False)  # stage_files' answers

    @property
    def version(self) -> str:
        """One hash over every code file (the whole checkout's code version)."""
        return _digest(self.files, self.files)

    def stage_files(self, run: Callable) -> list[str]:
        """The code files a stage function reaches (see the module docstring), sorted."""
        if run not in self._stage_files:
            self._stage_files[run] = self._reached_files(run)
        return self._stage_files[run]

    def _reached_files(self, run: Callable) -> list[str]:
        own, entries = _function_modules(run)
        reached = self._reach(entries)
        files = {self.modules[m] for m in reached | ({own} & set(self.modules))}
        packages = {m.split(".")[0] for m in reached}
        files |= {path for path in self.files if not path.endswith(".py") and path.split("/")[0] in packages}
        return sorted(files)

    def stage_version(self, run: Callable) -> str:
        """The hash of the code files a stage function reaches."""
        return _digest(self.stage_files(run), self.files)

    def _reach(self, entries: Iterable[str]) -> set[str]:
        todo = [m for m in entries if m in self.modules]
        reached: set[str] = set()
        while todo:
            module = todo.pop()
            if module in reached:
                continue
            reached.add(module)
            parts = module.split(".")
            todo += [".".join(parts[:k]) for k in range(1, len(parts)) if ".".join(parts[:k]) in self.modules]
            todo += self.imports.get(module, ())
            if module in self.dynamic:
                package = module if self.modules[module].endswith("__init__.py") else ".".join(parts[:-1])
                todo += [m for m in self.modules if m.startswith(package + ".")]
        return reached


def _digest(paths: Iterable[str], hashes: dict[str, str]) -> str:
    digest = hashlib.sha256()
    for path in sorted(paths):
        digest.update(path.encode() + b"\0" + bytes.fromhex(hashes[path]))
    return digest.hexdigest()


def snapshot(root: Path | None = None) -> CodeSnapshot:
    """Read every code file of the project's packages under ``root`` (default: this checkout) once."""
    root = root or Path(__file__).resolve().parents[2]
    code = CodeSnapshot(root, {})
    sources = {}
    for package in CODE_PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix not in CODE_SUFFIXES or "__pycache__" in path.parts or not path.is_file():
                continue
            relative = path.relative_to(root)
            data = path.read_bytes()
            code.files[relative.as_posix()] = hashlib.sha256(data).hexdigest()
            if path.suffix == ".py":
                name = _module_name(relative)
                code.modules[name] = relative.as_posix()
                sources[name] = data.decode()
    for name, source in sources.items():
        imported = module_imports(source, code.modules[name])
        code.imports[name] = {m for m in imported if m in code.modules and m != name}
        if any(marker in source for marker in DYNAMIC_IMPORTS):
            code.dynamic.add(name)
    return code


def code_version(root: Path | None = None) -> str:
    """A SHA-256 over the relative path and bytes of every code file of the project's packages."""
    return snapshot(root).version


def _function_modules(run: Callable) -> tuple[str, set[str]]:
    """A function's own module (whose file it runs, but not all that the file imports for its other
    functions), and the modules it reaches directly: those of the global names its code (and the same
    module's functions it calls) uses, and the imports in its body."""
    while isinstance(run, functools.partial):
        run = run.func
    own = run.__module__
    found: set[str] = set()
    seen: set[types.CodeType] = set()
    todo = [run]
    while todo:
        function = todo.pop()
        code = getattr(function, "__code__", None)
        if code is None or code in seen:
            continue
        seen.add(code)
        try:
            found |= module_imports(inspect.getsource(function), "<stage>")
        except (OSError, TypeError):
            pass
        names = set()
        stack = [code]
        while stack:
            current = stack.pop()
            names.update(current.co_names)
            stack += [c for c in current.co_consts if isinstance(c, types.CodeType)]
            # A benchmarks/ script named by a string (a speed stage's benchmark("loop_rate")).
            found.update(f"benchmarks.{c}" for c in current.co_consts if isinstance(c, str) and c.isidentifier())
        for name in names:
            value = function.__globals__.get(name)
            if isinstance(value, types.ModuleType):
                found.add(value.__name__)
            elif getattr(value, "__module__", None):
                found.add(value.__module__)
                if inspect.isfunction(value) and value.__module__ == own:
                    todo.append(value)
    return own, found - {own}
