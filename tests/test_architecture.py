"""The import rules of ``pyilc`` (read from the source with ``ast``, every
import statement, those inside functions included): imports run one way
(no circle), the learning laws know nothing of FMI, the plant wrapper knows
nothing of learning, and ``pyilc run`` does not load the FMU builder (nor
``import pyilc`` anything before a name is used)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parent.parent / "pyilc"


def imports_of(path: Path) -> set[str]:
    """The modules ``path`` imports: pyilc's by their module name (``laws``), others by their top name (``fmpy``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                found.update([node.module.split(".")[0]] if node.module else [a.name for a in node.names])
            elif node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
    return found


MODULES = {p.stem: imports_of(p) for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__")}


def pyilc_imports(name: str) -> set[str]:
    return {m for m in MODULES[name] if m in MODULES}


def test_imports_run_one_way():
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for other in sorted(pyilc_imports(name)):
            if state.get(other) == "open":
                pytest.fail(f"a circle of imports: {' -> '.join([*path, name, other])}")
            if other not in state:
                visit(other, [*path, name])
        state[name] = "done"

    for module in sorted(MODULES):
        if module not in state:
            visit(module, [])


def reachable(name: str) -> set[str]:
    seen, todo = set(), [name]
    while todo:
        for other in pyilc_imports(todo.pop()):
            if other not in seen:
                seen.add(other)
                todo.append(other)
    return seen


@pytest.mark.parametrize("module", ["laws", "registry", "signals", "realization", "feedback", "convergence"])
def test_the_learning_side_knows_nothing_of_fmi(module):
    reached = reachable(module) | {module}
    assert not reached & {"plant", "compiled", "experiment", "runner", "export"}, sorted(reached)
    assert not any("fmpy" in MODULES[m] or "fmu_build" in MODULES[m] for m in reached), sorted(reached)


@pytest.mark.parametrize("module", ["plant", "compiled"])
def test_the_plant_wrapper_knows_nothing_of_learning(module):
    reached = reachable(module) | {module}
    assert not reached & {"laws", "registry", "learning", "config", "runner", "lifted"}, sorted(reached)


def loaded_by(statement: str, candidates: set[str]) -> list[str]:
    code = f"import sys; {statement}; print(sorted(set(sys.modules) & set({sorted(candidates)!r})))"
    return eval(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def test_the_command_line_does_not_load_the_fmu_builder_nor_matplotlib():
    assert loaded_by("import pyilc.cli", {"fmu_build", "jinja2", "lxml", "matplotlib"}) == []


def test_scipy_signal_is_loaded_with_the_laws_before_any_fmu_is_opened():
    """Imported beside a live FMU that embeds Python (pythonfmu's), scipy.signal has corrupted the heap (2 of 18
    parallel runs aborted): it is imported with the signals module, never first when a Q filter is built."""
    assert loaded_by("import pyilc.signals", {"scipy.signal"}) == ["scipy.signal"]


def test_import_pyilc_loads_no_module_until_a_name_is_used():
    assert loaded_by("import pyilc", {"pyilc.laws", "pyilc.plant", "numpy", "fmpy"}) == []
    assert loaded_by("import pyilc; pyilc.RunConfig", {"pyilc.config", "pyilc.export"}) == ["pyilc.config"]
