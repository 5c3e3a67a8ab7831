"""The learning leaves Python: ``pyilc learner --config F --out DIR`` builds,
from a run configuration, the learner FMU (FMI 2 and 3, native C: the
configured PD-family law, or norm-optimal ILC with the Riccati gains pyilc
computes, learning one trial per simulation, see ``fmu_build.learner``) and the system files that connect the configured
plant to it: ``DIR/system.ssp`` (with OMSimulator's annotation) and, for an
FMI 2 plant, ``DIR/osp/`` (libcosim).

Each simulation of the system from 0 to ``plant.stop_time`` is one trial;
the learner keeps what it learned in the folder its String parameter
``store`` names (``ilc_store`` in the working directory by default). Thirty
simulations give the learning curve of ``pyilc run --trials 30``: the
learner's update is pyilc's, operation for operation
(``tests/test_learner.py`` checks it).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmu_build.codegen import table_size_problem
from fmu_build.learner import DEFAULT_STORE, Learner, RiccatiUpdate, learner_spec

from ..errors import ConfigError
from ..experiment.config import RunConfig, has_input_limits, to_toml
from ..experiment.setup import Experiment
from ..laws.registry import law_entry, law_names
from ..run.history import AT_LIMIT, history_fields
from ..signals import SETTLED_AFTER_S
from ..run.rundir import check_output_folder, file_hashes
from .loop_files import LoopFiles, exogenous_note, plant_facts, plant_parameters, signal_of, write_loop

LEARNER = "learner"
"""The learner's element name in the system files (the plant's is ``loop_files.PLANT``)."""


@dataclass
class LearnerBuild(LoopFiles):
    """What ``build_learner`` wrote.

    Attributes
    ----------
    fmus : dict of int to Path
        The learner FMUs by FMI version (2, 3).
    ssp : Path
        The SSP system of learner and plant.
    osp : Path or None
        The OSP system structure (None for an FMI 3 plant).
    connections : list of (str, str, str, str)
        (from element, variable, to element, variable), each wire.
    notes : list of str
        What the user should know of the learner.
    configuration_sha256 : str
        The configuration's identity, kept in every store it makes.

    Examples
    --------
    ``build_learner`` returns one (its example builds the FMUs); its fields:

    >>> import dataclasses, pyilc
    >>> [f.name for f in dataclasses.fields(pyilc.LearnerBuild)]
    ['fmus', 'ssp', 'osp', 'connections', 'notes', 'configuration_sha256']
    """

    configuration_sha256: str = field(kw_only=True)


def configuration_sha256(config: RunConfig) -> str:
    """The identity of what a learner learns: the configuration (without
    ``trials``, which the simulations count) and the contents of the files
    it names. ``settled_after_s`` at its default is left out, so a store
    made before the key existed keeps its identity."""
    data = config.to_dict()
    data.pop("trials", None)
    if data.get("settled_after_s") == SETTLED_AFTER_S:
        del data["settled_after_s"]
    text = json.dumps({"configuration": data, "files": file_hashes(config)}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _check_learnable(config: RunConfig) -> None:
    """A ConfigError for what the learner cannot run, before anything is built."""
    entry = law_entry(config.law.name)
    if entry.learner is None:
        learnable = [name for name in law_names() if law_entry(name).learner is not None]
        raise ConfigError(f"law.name = {config.law.name!r}: the learner FMU runs {', '.join(learnable)}; run this "
                          "law with `pyilc run`, or export its learned controller with `pyilc export`")
    if config.plant.input_rate_steps() is not None:
        raise ConfigError(f"plant.input_rate_max = {config.plant.input_rate_max!r}: the learner FMU does not limit "
                          "its input's rate (run the law with `pyilc run`)")
    if config.law.linearisation != "pulse":
        raise ConfigError(f"law.linearisation = {config.law.linearisation!r}: the learner FMU runs a model compiled "
                          "in; it cannot linearise the plant along each trial, which takes experiments on the plant "
                          "between simulations (use linearisation = \"pulse\", or `pyilc run`)")
    if config.law.model_update != "once":
        raise ConfigError(f"law.model_update = {config.law.model_update!r}: the learner FMU runs the model "
                          "identified once, compiled in; it cannot run experiments on the plant between "
                          "simulations (use model_update = \"once\", or `pyilc run`)")
    plant = config.plant
    _check_tables((plant.n_steps + 1) * (len(plant.inputs) + len(plant.tracked)),  # the reference, the feed-forward
                  f"a learner of {plant.n_steps + 1:,} samples")
    if config.noise_std or config.disturbance_amplitude:
        raise ConfigError(f"noise_std = {config.noise_std:g} and disturbance_amplitude = "
                          f"{config.disturbance_amplitude:g}: the learner FMU learns on the plant as the system "
                          "connects it, without pyilc's simulated noise and disturbance; set both to 0")


def _check_tables(numbers: int, what: str) -> None:
    """A ConfigError when C tables of ``numbers`` numbers are more than the compiler is given
    (``fmu_build.codegen.table_size_problem``)."""
    too_many = table_size_problem(numbers, what)
    if too_many:
        raise ConfigError(f"{too_many}: use a larger plant.step_size or a shorter plant.stop_time")


def learner_of(config: RunConfig) -> tuple[Learner, dict]:
    """The learner of ``config`` and the plant's ``VariableFacts`` of the
    signals the system connects (ConfigError for a configuration the
    learner cannot run, PlantError for an FMU without the signals)."""
    _check_learnable(config)
    with Experiment(config) as experiment:
        built = experiment.law
        law = law_entry(config.law.name).learner(built)
        recorded, reference = list(experiment.plant.recorded), experiment.reference
    plant = config.plant
    fed_back_names = [recorded[c] for c in law.feedback_columns]
    measured = list(dict.fromkeys([*plant.tracked, *fed_back_names]))
    exogenous = plant.exogenous_series()
    facts = plant_facts(config, exogenous)
    n, m = plant.n_steps + 1, len(plant.inputs)
    q = law.q_filter
    limits = plant.input_limits()
    lower, upper = limits if limits is not None else (np.full(m, -np.inf), np.full(m, np.inf))
    learner = Learner(
        drives=[signal_of(facts[name]) for name in plant.inputs],
        measures=[signal_of(facts[name]) for name in measured],
        tracked=[measured.index(name) for name in plant.tracked],
        fed_back=[measured.index(name) for name in fed_back_names],
        reference=reference,
        initial_feedforward=built.initial_input if built.initial_input is not None else np.zeros((n, m)),
        gains=dict(law.gains), used=law.used, lead=law.lead, angle=law.angle, delay=law.delay,
        step_size=plant.step_size,
        q_sections=q.sections if q is not None else np.zeros((0, 6)),
        q_initial=q.steady_state() if q is not None else np.zeros((0, 2)), q_padlen=q.padlen if q is not None else 0,
        lower=np.asarray(lower, dtype=float), upper=np.asarray(upper, dtype=float), limited=has_input_limits(config),
        at_limit=AT_LIMIT, configuration=to_toml(config), configuration_sha256=configuration_sha256(config),
        history_header=",".join(history_fields(list(plant.tracked), has_input_limits(config),
                                               settled_after_s=config.settled_after_s)),
        settled_after_s=config.settled_after_s, divergence_bound=config.divergence_bound,
        description=f"The {config.law.name} law, learning one trial per simulation of {Path(plant.fmu).name}",
        riccati=RiccatiUpdate(*law.riccati) if law.riccati is not None else None,
        exogenous=[signal_of(facts[name]) for name in exogenous],
        exogenous_table=np.column_stack(list(exogenous.values())) if exogenous else None)
    return learner, facts


def build_learner(config: RunConfig, out_dir: Path | str) -> LearnerBuild:
    """Build the learner of ``config`` into ``out_dir``: ``fmi2/`` and
    ``fmi3/`` ``IlcLearner.fmu``, ``system.ssp`` and (an FMI 2 plant)
    ``osp/``. Nothing is written when the configuration cannot be learned
    in the learner.

    Parameters
    ----------
    config : RunConfig
        The law, plant and reference the learner runs (its gains become
        the learner FMU's parameters).
    out_dir : str or Path
        Where to write (created).

    Returns
    -------
    LearnerBuild
        The learner FMUs by FMI version and the system files.

    Raises
    ------
    ConfigError
        A law the learner does not run (gradient ILC; norm-optimal ILC
        without its Riccati solver or with input limits), simulated noise or a
        disturbance, or an output folder that is a file.

    Examples
    --------
    >>> import pyilc, tempfile
    >>> built = pyilc.build_learner(pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}), tempfile.mkdtemp())
    >>> sorted(built.fmus), built.fmus[3].name  # compiled here: a C compiler is needed
    ([2, 3], 'IlcLearner.fmu')
    """
    out = Path(out_dir)
    check_output_folder(out)
    learner, facts = learner_of(config)
    plant = config.plant
    _check_tables(learner.table_numbers, f"the {config.law.name} learner of {learner.samples:,} samples")
    version = int(float(facts[plant.inputs[0]].fmi_version))
    exogenous = {s.name: learner.exogenous_table[:, j] for j, s in enumerate(learner.exogenous)}
    files = write_loop(lambda work: learner_spec(learner, work), LEARNER, Path(plant.fmu), version,
                       [s.name for s in learner.drives] + list(exogenous), [s.name for s in learner.measures],
                       plant_parameters(plant, facts, exogenous), plant.stop_time, plant.step_size, "LearningLoop",
                       "Parameters", out)
    notes = files.notes + ([exogenous_note(plant, exogenous, "learner")] if exogenous else [])
    if learner.delay == 0 and learner.fed_back:
        notes.append("the learner's feedback has direct feedthrough (law.feedback_delay_samples = 0): run the system "
                     "in a master that orders the loop by its dependencies (OMSimulator does)")
    notes.append(f"each simulation is one trial; the learning is kept in the folder the learner's store parameter "
                 f"names (default {DEFAULT_STORE!r}, in the working directory)")
    return LearnerBuild(files.fmus, files.ssp, files.osp, files.connections, notes,
                        configuration_sha256=learner.configuration_sha256)
