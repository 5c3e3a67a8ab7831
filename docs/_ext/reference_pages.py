"""The documentation pages generated from the code, so that they cannot
drift from it: the configuration reference (every key of a run
configuration, its default and its description, from the configuration's
dataclasses and their numpydoc Parameters sections) and the API reference
(every name in ``pyilc.__all__`` and the builder's public functions)."""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

from numpydoc.docscrape import NumpyDocString

import pyilc
from pyilc.experiment.config import LawConfig, RunConfig
from pyilc.experiment.reference import ReferenceConfig
from pyilc.plant.options import TOML_KEYS, PlantOptions

TABLES = (("", RunConfig), ("plant", PlantOptions), ("reference", ReferenceConfig), ("law", LawConfig))
"""Each table of a configuration file and the dataclass that holds it."""

BUILDER_API = ("fmu_build.builder.build_fmu", "fmu_build.builder.build_all", "fmu_build.builder.BuiltFmu",
               "fmu_build.model_spec.ModelSpec", "fmu_build.lti.read_spec", "fmu_build.lti.LtiSystem",
               "fmu_build.lti.lti_spec", "fmu_build.learned_controller.LearnedController",
               "fmu_build.learned_controller.learned_controller_spec", "fmu_build.system_files.write_system_ssp",
               "fmu_build.system_files.write_system_osp")
"""The builder's public functions and classes."""


def field_descriptions(cls) -> dict[str, str]:
    """Field name -> the description its class's numpydoc Parameters section gives."""
    doc = NumpyDocString(inspect.getdoc(cls) or "")
    out = {}
    for parameter in doc["Parameters"]:
        text = " ".join(parameter.desc).strip()
        for name in parameter.name.split(","):
            out[name.strip()] = text
    return out


def configuration_keys() -> list[tuple[str, str, str]]:
    """(key, default, description) of every key of a run configuration, in
    the order of the dataclasses' fields; a field without a description is a
    ValueError (the docs test calls this)."""
    rows = []
    for table, cls in TABLES:
        described = field_descriptions(cls)
        defaults = cls()
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(f.type) or f.name in ("plant", "reference", "law"):
                continue
            name = TOML_KEYS.get(f.name, f.name) if cls is PlantOptions else f.name
            key = f"{table}.{name}" if table else name
            if f.name not in described:
                raise ValueError(f"configuration key {key} has no description in {cls.__name__}'s docstring")
            rows.append((key, repr(getattr(defaults, f.name)), described[f.name]))
    return rows


def configuration_page() -> str:
    lines = ["# Configuration reference", "",
             "Every key of a run configuration (TOML), generated from the configuration's own dataclasses: "
             "its default (that of the default experiment and `ocl-pd-beta`; every other law has its own defaults "
             "for its gains, lead and Q cut-off, listed in the [results](../results.md)) and what it means. "
             "`pyilc run` writes the configuration it used, every value resolved, to its folder's `config.toml`.",
             "", "| key | default | meaning |", "| --- | --- | --- |"]
    for key, default, text in configuration_keys():
        cell = text.replace("|", "\\|")
        lines.append(f"| `{key}` | `{default}` | {cell} |")
    return "\n".join(lines) + "\n"


def public_names() -> list[tuple[str, str]]:
    """(qualified name, kind: class, function or data) of every name in
    ``pyilc.__all__`` and of the builder's public API."""
    out = []
    for name in pyilc.__all__:
        value = getattr(pyilc, name)
        module = getattr(value, "__module__", None) or "pyilc"
        qualified = f"{module}.{name}" if inspect.isclass(value) or inspect.isfunction(value) else f"pyilc.{name}"
        kind = "class" if inspect.isclass(value) else "function" if callable(value) else "data"
        out.append((qualified, kind))
    for qualified in BUILDER_API:
        module, _, name = qualified.rpartition(".")
        value = getattr(__import__(module, fromlist=[name]), name)
        out.append((qualified, "class" if inspect.isclass(value) else "function"))
    return out


def api_page() -> str:
    lines = ["# API reference", "",
             "Every name `import pyilc` offers (`pyilc.__all__`: each imported when first used) and the FMU "
             "builder's public functions, from their docstrings.", ""]
    section = None
    for qualified, kind in public_names():
        top = "The FMU builder: `fmu_build`" if qualified.startswith("fmu_build") else "`pyilc`"
        if top != section:
            lines += [f"## {top}", ""]
            section = top
        directive = {"class": "autoclass", "function": "autofunction", "data": "autodata"}[kind]
        lines += ["```{eval-rst}", f".. {directive}:: {qualified}", "   :no-index:" if kind == "data" else "",
                  "```", ""]
    return "\n".join(lines) + "\n"


def write_all(folder: Path) -> None:
    """Write the generated pages into ``folder`` (only when they changed, so
    that a rebuild does not redo every page)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (("configuration.md", configuration_page()), ("api.md", api_page())):
        path = folder / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
