"""The import rules of ``pyilc`` (read from the source with ``ast``, every
import statement, those inside functions included): imports run one way
(no circle), the learning laws know nothing of FMI, the plant wrapper knows
nothing of learning, and ``pyilc run`` does not load the FMU builder."""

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


def test_the_command_line_does_not_load_the_fmu_builder():
    code = ("import sys, pyilc.cli; print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'fmu_build', 'jinja2', 'lxml'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
