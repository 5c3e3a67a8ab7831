"""The layout of ``pyilc`` and its import rules (read from the source with
``ast``, every import statement, those inside functions included): imports
run one way (no circle), each package imports only the packages below it
(``docs/architecture.md``), the learning laws know nothing of FMI, the plant
wrapper knows nothing of learning, and ``pyilc run`` does not load the FMU
builder (nor ``import pyilc`` anything before a name is used)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
PACKAGE = ROOT / "pyilc"

GROUND = {"pyilc.errors", "pyilc.embedded_python", "pyilc.textfiles", "pyilc.signals", "pyilc.butterworth",
          "pyilc.native", "pyilc.versions", "pyilc.feedback", "pyilc.convergence", "pyilc.cluster"}
"""The modules at the top of the package that every layer may use."""

MAY_IMPORT = {
    "ground": {"ground"},
    "plant": {"ground", "plant"},
    "laws": {"ground", "laws"},
    "model": {"ground", "plant", "laws", "model"},
    "experiment": {"ground", "plant", "laws", "model", "experiment"},
    "run": {"ground", "plant", "laws", "model", "experiment", "run"},
    "analysis": {"ground", "plant", "laws", "model", "experiment", "run", "analysis"},
    "export": {"ground", "plant", "laws", "model", "experiment", "run", "export"},
    "cli": {"ground", "plant", "laws", "model", "experiment", "run", "analysis", "export", "cli"},
}
"""Which layer may import which: the table of ``docs/architecture.md``. The
package itself (``pyilc``, for ``__version__``) is open to every layer: its
``__init__`` imports nothing until a name is used."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


FILES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports_of(path: Path) -> set[str]:
    """The modules ``path`` imports: pyilc's by their dotted names (``pyilc.laws.pd``), others by their top name
    (``fmpy``)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                submodules = {f"{target}.{a.name}" for a in node.names} & set(FILES)
                found.update(submodules or {target})
            elif node.module:
                found.add(node.module if node.module.startswith("pyilc") else node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            found.update(a.name if a.name.startswith("pyilc") else a.name.split(".")[0] for a in node.names)
    return found


MODULES = {name: imports_of(path) for name, path in FILES.items()}


def layer_of(module: str) -> str | None:
    """The layer of a pyilc module (None for the package itself)."""
    if module == "pyilc":
        return None
    if module in GROUND:
        return "ground"
    if module in ("pyilc.cli", "pyilc.__main__"):
        return "cli"
    return module.split(".")[1]


def pyilc_imports(name: str) -> set[str]:
    return {m for m in MODULES[name] if m in MODULES}


def test_every_module_is_in_a_layer():
    for module in MODULES:
        layer = layer_of(module)
        assert layer is None or layer in MAY_IMPORT, f"{module} is in no layer of docs/architecture.md"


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


@pytest.mark.parametrize("module", sorted(MODULES))
def test_each_module_imports_only_the_layers_below_its_own(module):
    layer = layer_of(module)
    if layer is None:
        return
    wrong = sorted(m for m in pyilc_imports(module) if layer_of(m) is not None and layer_of(m) not in MAY_IMPORT[layer])
    assert not wrong, f"{module} ({layer}) imports {wrong}: {layer} may import {sorted(MAY_IMPORT[layer])}"


def reachable(name: str) -> set[str]:
    seen, todo = set(), [name]
    while todo:
        for other in pyilc_imports(todo.pop()):
            if other not in seen:
                seen.add(other)
                todo.append(other)
    return seen


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer_of(m) in ("laws", "ground")))
def test_the_learning_side_knows_nothing_of_fmi(module):
    reached = reachable(module) | {module}
    assert not {layer_of(m) for m in reached} - {"laws", "ground", None}, sorted(reached)
    assert not any("fmpy" in MODULES[m] or "fmu_build" in MODULES[m] for m in reached), sorted(reached)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer_of(m) == "plant"))
def test_the_plant_wrapper_knows_nothing_of_learning(module):
    reached = reachable(module) | {module}
    assert not {layer_of(m) for m in reached} - {"plant", "ground", None}, sorted(reached)


def loaded_by(statement: str, candidates: set[str]) -> list[str]:
    code = f"import sys; {statement}; print(sorted(set(sys.modules) & set({sorted(candidates)!r})))"
    return eval(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def test_the_command_line_loads_nothing_heavy_until_a_command_runs():
    """`pyilc --help` starts at once: the parser reads the law names from the registry only when asked."""
    heavy = {"fmu_build", "jinja2", "lxml", "matplotlib", "numpy", "scipy", "fmpy", "pyilc.laws",
             "pyilc.experiment.config"}
    assert loaded_by("import pyilc.cli; pyilc.cli.build_parser()", heavy) == []
    law_option = ("import pyilc.cli; run = pyilc.cli.build_parser()._subparsers._group_actions[0].choices['run']; "
                  "law = next(a for a in run._actions if a.dest == 'law'); assert 'ocl-pd-beta' in law.choices")
    assert loaded_by(law_option, {"pyilc.laws"}) == ["pyilc.laws"]  # read when asked


def test_import_pyilc_loads_no_module_until_a_name_is_used():
    assert loaded_by("import pyilc", {"pyilc.laws", "pyilc.plant", "numpy", "fmpy"}) == []
    assert loaded_by("import pyilc; pyilc.RunConfig", {"pyilc.experiment.config", "pyilc.export.run_export"}) \
        == ["pyilc.experiment.config"]


def test_a_run_without_a_scheduler_loads_neither_the_cluster_nor_the_package_metadata():
    """Dask's connection and importlib.metadata (the email package with it) cost a default run's start-up."""
    assert loaded_by("import pyilc.run.runner, pyilc.cli", {"pyilc.cluster", "importlib.metadata"}) == []
