"""The documentation's generated pages cover the code, its links resolve,
and the examples in the main entry points' docstrings run."""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import reference_pages  # noqa: E402

RESULT_TYPES = {"RunResult", "Comparison", "TrialMetrics", "Analysis", "Export", "LearnerBuild", "LearnerStore", "Trial",
                "TrialOutcome", "LearningSummary", "LawAnalysis", "FrozenLaw", "AnalysisSetting", "LearnerLaw"}
"""Public classes a user reads (pyilc returns them) rather than calls: their pages describe their attributes."""

ERRORS = {"PyilcError", "ConfigError", "PlantError", "DivergenceError", "ExportError", "StoreError"}


def public_callables() -> dict[str, object]:
    import pyilc
    return {name: getattr(pyilc, name) for name in pyilc.__all__ if callable(getattr(pyilc, name))}


def doctested_modules() -> list[str]:
    """The module of every public name (where its example lives), and those of other examples."""
    modules = {value.__module__ for value in public_callables().values()}
    return sorted(modules | {"pyilc.signals", "pyilc.experiment.reference", "pyilc.embedded_python"})


def test_every_configuration_key_has_its_default_and_a_description():
    rows = {key: (default, text) for key, default, text in reference_pages.configuration_keys()}
    assert {"trials", "plant.fmu", "plant.outputs", "reference.kind", "law.psi1", "law.options"} <= set(rows)
    assert rows["law.lead_samples"][0] == "450" and rows["plant.outputs"][0] == "['tip_angle']"
    assert rows["law.lead_time"][0] == "0.45"  # the key resolved into lead_samples, with the default law's lead in s
    assert all(text for _, text in rows.values())
    from pyilc.experiment.config import LEAD_KEYS, LawConfig, RunConfig
    from pyilc.experiment.reference import ReferenceConfig
    from pyilc.plant.options import PlantOptions
    fields = sum(len([f for f in dataclasses.fields(c) if f.name not in ("plant", "reference", "law")])
                 for c in (RunConfig, PlantOptions, ReferenceConfig, LawConfig))
    assert len(rows) == fields + len(LEAD_KEYS) - 1


def test_every_law_option_has_its_default_a_description_and_its_key_of_then():
    rows = {(law, key): (default, text) for law, key, default, text in reference_pages.law_option_keys()}
    assert rows["norm-optimal", "law.options.weight"][0] == "1e-10"
    assert "(earlier: `law.norm_optimal_weight`, still read)" in rows["norm-optimal", "law.options.weight"][1]
    assert rows["gradient-cg", "law.options.adjoint"][0] == "'auto'" and ("ocl-pd", "law.options.angle") not in rows
    assert "## Each law's own keys" in reference_pages.configuration_page()


def test_a_key_without_a_description_stops_the_docs_build(monkeypatch):
    from pyilc.experiment.config import RunConfig
    monkeypatch.setattr(RunConfig, "__doc__", RunConfig.__doc__.replace("    seed : int\n", "    sead : int\n"))
    with pytest.raises(ValueError, match="configuration key seed has no description in RunConfig's docstring"):
        reference_pages.configuration_keys()


def test_the_api_page_names_every_public_name():
    import pyilc
    names = {q.rpartition(".")[2] for q, _ in reference_pages.public_names()}
    assert set(pyilc.__all__) <= names and {"build_fmu", "LearnedController"} <= names


def markdown_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


@pytest.mark.parametrize("page", [p for p in markdown_files() if "_build" not in p.parts and "generated" not in p.parts],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
        if re.match(r"[a-z]+://", target):
            continue
        resolved = page.parent / target
        generated = (ROOT / "docs" / "generated" / resolved.name) if "generated" in target else None
        assert resolved.exists() or generated is not None, f"{page.name}: {target}"


@pytest.mark.parametrize("page", [p for p in markdown_files() if "_build" not in p.parts and "generated" not in p.parts],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_holds_a_control_character(page):
    """A backslash sequence written through a Python string (\\b of \\big, \\a of \\alpha) becomes one."""
    found = [(n, line) for n, line in enumerate(page.read_text().splitlines(), 1) if re.search(r"[\x00-\x08\x0b-\x1f]", line)]
    assert not found, found


@pytest.mark.parametrize("module", doctested_modules())
def test_the_docstring_examples_run(module, fmu_dir, tmp_path, monkeypatch):
    """As a user runs them, in a folder where ``python -m fmu_build --out build`` has built the arm."""
    (tmp_path / "build").symlink_to(fmu_dir, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("name", sorted(public_callables()))
def test_every_public_name_says_its_parameters_what_it_returns_and_shows_its_use(name):
    """numpydoc sections for the API pages: Parameters (or, for a result, Attributes) where it takes any,
    Returns where a function returns something, and a runnable example on every one."""
    import inspect

    from numpydoc.docscrape import NumpyDocString
    value = public_callables()[name]
    text = inspect.getdoc(value) or ""
    doc = NumpyDocString(text)
    try:
        taken = [p for p in inspect.signature(value).parameters if p not in ("self", "args", "kwargs")]
    except ValueError:  # an exception class of Python's own signature
        taken = []
    if taken and name not in ERRORS or name == "DivergenceError":
        section = "Attributes" if name in RESULT_TYPES else "Parameters"
        assert doc[section] or doc["Parameters"], f"{name}: no {section} section"
        described = {n.strip() for p in (doc["Parameters"] or doc["Attributes"]) for n in p.name.split(",")}
        assert set(taken) <= described, f"{name}: {sorted(set(taken) - described)} not described"
    if inspect.isfunction(value) and inspect.signature(value).return_annotation not in (None, "None"):
        assert doc["Returns"], f"{name}: no Returns section"
    assert ">>>" in text, f"{name}: no example"


def test_getting_starteds_own_fmu_example_runs_as_the_page_says(tmp_path):
    """The page's "Any FMU" commands, in order, in a fresh folder: its shell lines (``.venv/bin/`` this
    environment's, ``examples/`` the repository's), its msd.toml, and the two runs it shows, which learn as its
    table says (the mass-spring-damper 0.0469 -> 3.13e-5 m in 15 trials)."""
    import subprocess
    page = (ROOT / "docs" / "getting-started.md").read_text()
    section = page[page.index("## Any FMU"):]
    blocks = re.findall(r"```(sh|toml)\n(.*?)```", section, re.S)
    assert [kind for kind, _ in blocks[:3]] == ["sh", "toml", "sh"]
    (tmp_path / "msd.toml").write_text(blocks[1][1])
    bin_dir = Path(sys.executable).parent
    for kind, text in (blocks[0], blocks[2]):
        for line in text.strip().splitlines():
            command = line.split("   #")[0].strip().replace(".venv/bin/", f"{bin_dir}/").replace(
                "examples/", f"{ROOT}/examples/")
            done = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, (command, done.stdout[-1500:], done.stderr[-1500:])
    history = (tmp_path / "out" / "msd" / "history.csv").read_text().splitlines()
    assert len(history) == 16
    first, last = (float(row.split(",")[2]) for row in (history[1], history[-1]))
    assert round(first, 4) == 0.0469 and round(last, 7) == 3.13e-5
    assert (tmp_path / "out" / "quick" / "history.csv").exists()
