"""The documentation pages generated from the code, so that they cannot
drift from it: the configuration reference (every key of a run
configuration, its default and its description, from the configuration's
dataclasses and their numpydoc Parameters sections) and the API reference
(every name in ``pyilc.__all__``, grouped by task, a page each, and the
sweep's and the builder's public functions)."""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

from numpydoc.docscrape import NumpyDocString

import pyilc
from pyilc.experiment.arm import ARM_PLANT, arm_plant_options
from pyilc.experiment.config import LAW_DEFAULTS, LEAD_KEYS, LawConfig, RunConfig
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
        defaults = arm_plant_options() if cls is PlantOptions else cls()  # the default experiment's: the arm's
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(f.type) or f.name in ("plant", "reference", "law"):
                continue
            name = TOML_KEYS.get(f.name, f.name) if cls is PlantOptions else f.name
            key = f"{table}.{name}" if table else name
            if f.name not in described:
                raise ValueError(f"configuration key {key} has no description in {cls.__name__}'s docstring")
            rows.append((key, repr(getattr(defaults, f.name)), described[f.name]))
            if f"{table}.{f.name}" in LEAD_KEYS:  # the other way to give it, resolved into this field
                other = next(k for k in LEAD_KEYS if k != key).split(".")[1]
                rows.append((f"{table}.{other}", repr(LAW_DEFAULTS[defaults.name][other]), described[other]))
    return rows


def law_option_keys() -> list[tuple[str, str, str, str]]:
    """(law, key, default, description) of every option of every registered
    law (``LawEntry.options``, the ``[law.options]`` table), each with the
    ``[law]`` key earlier versions had for it; an option without a
    description is a ValueError."""
    rows = []
    for name in pyilc.law_names():
        entry = pyilc.law_entry(name)
        then = {option: key for key, option in entry.aliases.items()}
        for key in entry.options:
            option = entry.option(key)
            if not option.description:
                raise ValueError(f"law {name}'s option {key} has no description in its registry entry")
            text = option.description + (f" (earlier: `law.{then[key]}`, still read)" if key in then else "")
            rows.append((name, f"law.options.{key}", repr(option.default), text))
    return rows


def configuration_page() -> str:
    lines = ["# Configuration reference", "",
             "Every key of a run configuration (TOML), generated from the configuration's own dataclasses: "
             "its default (that of the default experiment and `ocl-pd-beta`; every other law has its own defaults "
             "for its gains, lead and Q cut-off, listed in the [results](../results.md)) and what it means. "
             f"The defaults of {', '.join(f'`plant.{k}`' for k in ARM_PLANT)} are the flexible arm's: they hold "
             "where `plant.fmu` is not given or names an FMU built from the arm's model; for any other FMU these "
             "keys have no default (the configuration names the FMU's signals, or none: an empty list, \"\"). "
             "`pyilc run` writes the configuration it used, every value resolved, to its folder's `config.toml`.",
             "", "| key | default | meaning |", "| --- | --- | --- |"]
    for key, default, text in configuration_keys():
        cell = text.replace("|", "\\|")
        lines.append(f"| `{key}` | `{default}` | {cell} |")
    lines += ["", "## Each law's own keys", "",
              "The keys of one law, in its `[law.options]` table (its registry entry declares them with their "
              "defaults and checks; a key another law has is refused). The `[law]` keys earlier versions had for "
              "them are still read as these options, so configurations and run folders written before still load; "
              "such a key of another law is left out at its default and refused otherwise.", "",
              "| law | key | default | meaning |", "| --- | --- | --- | --- |"]
    for law, key, default, text in law_option_keys():
        cell = text.replace("|", "\\|")
        lines.append(f"| `{law}` | `{key}` | `{default}` | {cell} |")
    return "\n".join(lines) + "\n"


API_GROUPS = (
    ("Runs", "Describe an experiment once, run it into a resumable run folder or in memory, read its records.",
     ("RunConfig", "from_dict", "for_law", "load", "to_toml", "LAW_DEFAULTS", "IlcRun", "RunResult", "RunHistory",
      "TrialMetrics", "compare_laws", "Comparison", "learn", "Experiment", "build_law", "run_trials", "TrialOutcome", "zero_input_error",
      "Disturbance", "MeasurementNoise")),
    ("Plants and references", "Open a Co-Simulation FMU, step it through trials, make the path to follow.",
     ("FmuPlant", "PlantOptions", "arm_plant_options", "Trial", "open_plant", "plant_options", "reference_trajectory",
      "reference_signal", "read_reference_csv")),
    ("Learning laws", "The laws pyilc runs, their pieces, and the registry that makes a new law known to every "
     "command.",
     ("LAW_NAMES", "law_names", "law_entry", "register", "LawEntry", "LawOption", "LearningLaw", "TrialData", "PDLaw", "PDGains",
      "make_pd_law", "LinearPD", "PDFeedback", "NormOptimalLaw", "GradientLaw", "LinearExperiments", "PulseModel",
      "ZeroPhaseLowPass", "LearnerLaw")),
    ("Models and analysis", "Identify the lifted model of a plant, predict a law on it, measure errors.",
     ("analyze", "Analysis", "identify", "LiftedPlant", "PlantExperiments", "error_measures", "summarise",
      "LearningSummary", "LawAnalysis", "FrozenLaw", "AnalysisSetting")),
    ("Export and the learner FMU", "Take what was learned into other co-simulation tools.",
     ("export_run", "Export", "build_learner", "LearnerBuild", "read_store", "LearnerStore", "export_store")),
    ("Errors", "Every refusal is one of these, with a message that names the value and the limit.",
     ("PyilcError", "ConfigError", "PlantError", "DivergenceError", "ExportError", "StoreError", "RunFolderError",
      "IdentificationError")),
    ("Version", "", ("__version__",)),
)
"""The reference's sections, by task: (title, what the names are for, the names of ``pyilc.__all__``)."""

DATA_DESCRIPTIONS = {
    "__version__": "pyilc's version, a string (``pyilc --version`` prints it).",
    "LAW_DEFAULTS": "Each law's defaults for the keys of ``[law]`` a configuration leaves out, by law name: "
                    "a dict of dicts (``from_dict`` fills them in).",
    "LAW_NAMES": "The names of the laws registered when pyilc was imported, a tuple of str in the order "
                 "``pyilc run --law`` lists them (``law_names()`` includes laws registered later).",
}
"""What each data name of ``pyilc.__all__`` holds (a value has no docstring of its own)."""

SWEEP_API = ("pyilc.run.sweep.load_sweep", "pyilc.run.sweep.SweepSpec", "pyilc.run.sweep.run_sweep",
             "pyilc.run.sweep.SweepResult", "pyilc.run.sweep.LawBest", "pyilc.run.sweep.summarise")
"""The sweep's Python entry point (the ``sweep`` extra), documented beside the names ``import pyilc`` offers."""


def first_line(value) -> str:
    """The first sentence of a docstring, for a summary table."""
    doc = " ".join((inspect.getdoc(value) or "").split("\n\n")[0].split())
    sentence = doc.split(". ")[0].rstrip(".")
    for mark in (": ", "; ", " ("):  # a long first sentence: up to its first clause
        if len(sentence) > 120 and mark in sentence[40:]:
            sentence = sentence[:40 + sentence[40:].index(mark)]
    return sentence.replace("|", "\\|")


def kind_of(value) -> str:
    return "class" if inspect.isclass(value) else "function" if callable(value) else "data"


def public_names() -> list[tuple[str, str]]:
    """(qualified name, kind: class, function or data) of every name in
    ``pyilc.__all__`` (as ``pyilc.X``), the sweep's and the builder's
    public API."""
    out = [(f"pyilc.{name}", kind_of(getattr(pyilc, name))) for group in API_GROUPS for name in group[2]]
    for qualified in (*SWEEP_API, *BUILDER_API):
        module, _, name = qualified.rpartition(".")
        out.append((qualified, kind_of(getattr(__import__(module, fromlist=[name]), name))))
    return out


def _value(qualified: str):
    module, _, name = qualified.rpartition(".")
    return getattr(__import__(module, fromlist=[name]), name)


def name_page(qualified: str, kind: str) -> str:
    """The page of one public name: its docstring, signature (with types) and members."""
    lines = [f"# {qualified}", ""]
    if kind == "data":
        name = qualified.rpartition(".")[2]
        return "\n".join(lines + [DATA_DESCRIPTIONS[name], "", "```python", f">>> import pyilc",
                                   f">>> pyilc.{name}", repr(getattr(pyilc, name)) if name != "LAW_DEFAULTS"
                                   else "{'p': {...}, ...}", "```", ""])
    directive = "autoclass" if kind == "class" else "autofunction"
    return "\n".join(lines + ["```{eval-rst}", f".. {directive}:: {qualified}", "```", ""])


def api_pages() -> dict[str, str]:
    """The API reference: ``api/index.md`` (the names grouped by task, one line each) and a page per name."""
    missing = set(pyilc.__all__) - {n for g in API_GROUPS for n in g[2]}
    if missing:
        raise ValueError(f"public names in no section of the API reference: {sorted(missing)}")
    index = ["# API reference", "",
             "Every name `import pyilc` offers (each imported when first used, so `import pyilc` itself is quick), "
             "grouped by task, then the sweep's entry point and the FMU builder's. Each links to its page: its "
             "signature with types, its parameters and what it returns, with their units, and an example that "
             "the tests run. Signals are arrays of shape (N+1, channels) on the grid t_k = k h (s); units are "
             "the FMU's.", ""]
    pages = {}
    sections = [(title, text, [f"pyilc.{n}" for n in names]) for title, text, names in API_GROUPS]
    sections += [("Sweeps", "Run a law over a grid of gains, step sizes or parameters, locally or on Dask "
                  "(`pip install \"pyilc[sweep]\"`).", list(SWEEP_API)),
                 ("The FMU builder: `fmu_build`", "Build native FMI 2 and 3 FMUs from a model specification.",
                  list(BUILDER_API))]
    kinds = dict(public_names())
    for title, text, names in sections:
        index += [f"## {title}", "", *([text, ""] if text else []), "| name | what it is |", "| --- | --- |"]
        for qualified in names:
            value = _value(qualified)
            summary = DATA_DESCRIPTIONS[qualified.rpartition(".")[2]].split(". ")[0].rstrip(".") \
                if kinds[qualified] == "data" else first_line(value)
            index.append(f"| [`{qualified}`]({qualified}.md) | {summary} |")
            pages[f"{qualified}.md"] = name_page(qualified, kinds[qualified])
        index.append("")
    index += ["```{toctree}", ":hidden:", "", *[q for _, _, names in sections for q in names], "```", ""]
    pages["index.md"] = "\n".join(index)
    return pages


def write_all(folder: Path) -> None:
    """Write the generated pages into ``folder`` (only when they changed, so
    that a rebuild does not redo every page)."""
    pages = {"configuration.md": configuration_page(), **{f"api/{k}": v for k, v in api_pages().items()}}
    for name, text in pages.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
