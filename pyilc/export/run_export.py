"""The learned controller leaves Python: ``pyilc export RUN_DIR`` builds,
from a finished run, native co-simulation FMUs (FMI 2 and 3) of the
controller it learned (the last trial's feed-forward and the reference as
tables, the law's PD feedback with the last angle factor; see
``fmu_build.learned_controller``), and the system files that connect the
run's plant to it: ``system.ssp`` (SSP 1.0, with the run's parameters, horizon
and step, and OMSimulator's annotation) and ``osp/OspSystemStructure.xml``
(libcosim).

Which master replays the run: with ``law.feedback_delay_samples = 0`` the
command at t_k uses the measurement at t_k, and the controller declares
that direct feedthrough: a master that orders the loop by the
ModelStructure's dependencies (Gauss-Seidel, as OMSimulator's does) replays
the run. With 1 (or more) there is no feedthrough and a Jacobi master
(fmpy's ``simulate_ssp``, libcosim's fixed-step algorithm) replays it too.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmu_build.codegen import table_size_problem
from fmu_build.learned_controller import LearnedController, learned_controller_spec

from ..experiment.config import RunConfig, has_input_limits
from ..experiment.setup import feedback_of, reference_trajectory
from ..run.history import TrialMetrics
from ..run.rundir import FinishedTrials, RunFolder, check_output_folder, file_hashes
from ..signals import SETTLED_AFTER_S
from .loop_files import ExportError, LoopFiles, exogenous_note, plant_facts, plant_parameters, signal_of, write_loop

CONTROLLER = "controller"
"""The controller's element name in the system files (the plant's is ``loop_files.PLANT``)."""

@dataclass
class Export(LoopFiles):
    """What ``export_run`` wrote.

    Attributes
    ----------
    fmus : dict of int to Path
        The controller FMUs by FMI version (2, 3).
    ssp : Path
        The SSP system of controller and plant.
    osp : Path or None
        The OSP system structure (None when the plant is not FMI 2).
    connections : list of (str, str, str, str)
        (from element, variable, to element, variable), each wire.
    notes : list of str
        What the user should know of the export.
    delay : int
        The feedback's delay in samples (0: direct feedthrough).

    Examples
    --------
    ``export_run`` returns one (its example writes the FMUs); its fields:

    >>> import dataclasses, pyilc
    >>> [f.name for f in dataclasses.fields(pyilc.Export)]
    ['fmus', 'ssp', 'osp', 'connections', 'notes', 'delay']
    """

    delay: int = field(kw_only=True)


def controller_of(run_dir: Path, config: RunConfig, facts: dict, final: TrialMetrics,
                  exogenous: dict[str, np.ndarray]) -> tuple[LearnedController, list[str]]:
    """The learned controller of the finished run in ``run_dir`` (its last
    trial, whose history row is ``final``, checked by ``check_finished``)
    and notes on what it does not carry; ``facts`` are the plant's
    ``VariableFacts`` of its inputs, outputs, fed-back outputs and
    ``exogenous`` inputs (``PlantOptions.exogenous_series``, which the
    controller replays)."""
    folder = RunFolder(run_dir)
    trial = folder.load_trial(final.trial)
    if "u_ff" not in trial:
        raise ExportError(f"{folder.trial_path(final.trial)} has no feed-forward (u_ff): it was written by an older "
                          "pyilc; run the experiment again")
    plant = config.plant
    pd = feedback_of(config, final.factor)
    measured = list(config.law.feedback_outputs) if pd is not None else []
    notes = []
    if has_input_limits(config):
        notes.append("the run clipped its inputs at plant.input_min / input_max; the exported controller does not "
                     "clip its command (its feed-forward is inside the limits, its feedback may leave them)")
    if plant.input_rate_steps() is not None:
        notes.append("the run limited its inputs' rate (plant.input_rate_max); the exported controller does not "
                     "(its command may move faster than the run's applied inputs did)")
    if config.noise_std or config.disturbance_amplitude:
        notes.append("the run had measurement noise or a disturbance; the system files have neither, so they "
                     "replay the learned controller, not the run's last trial")
    none = np.zeros((len(plant.inputs), 0))  # no measured outputs, no gains
    controller = LearnedController(
        drives=[signal_of(facts[n]) for n in plant.inputs], measures=[signal_of(facts[n]) for n in measured],
        tracked=[signal_of(facts[n]) for n in plant.tracked], feedforward=trial["u_ff"],
        reference=reference_trajectory(config), psi=none if pd is None else pd.psi,
        phi=none if pd is None else pd.phi, factor=1.0 if pd is None else pd.factor,
        delay=0 if pd is None else pd.delay,
        step_size=plant.step_size,
        description=f"The {config.law.name} controller learned in {Path(run_dir).name} (trial {final.trial}, "
                    f"RMS error {final.rms_error:.4g})",
        exogenous=[signal_of(facts[n]) for n in exogenous],
        exogenous_table=np.column_stack(list(exogenous.values())) if exogenous else None)
    return controller, notes


def check_finished(folder: RunFolder, outputs: list[str], limited: bool = False,
                   settled_after_s: float = SETTLED_AFTER_S) -> FinishedTrials:
    """The trials of the folder's run (its history's settled columns from
    ``settled_after_s`` on), with an ExportError unless it
    finished as pyilc left it: ``summary.json`` written, the run not stopped
    by divergence, every trial's row and file intact and as many as the
    summary counts."""
    path = folder.path / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        raise ExportError(f"{folder.path} has no summary.json: the run did not finish (resume it with `pyilc run`)") \
            from None
    except (OSError, ValueError) as exc:
        raise ExportError(f"{path} cannot be read ({exc}): the run did not finish as pyilc left it") from None
    if summary.get("stopped"):
        raise ExportError(f"the run in {folder.path} diverged ({summary['stopped']}); its controller is not "
                          "exported")
    finished = folder.load_finished(outputs, limited=limited, settled_after_s=settled_after_s)
    if finished.problem:
        raise ExportError(f"{folder.path} is not an intact run: {finished.problem} (run `pyilc run` on it again to "
                          "recover the trials, then export)")
    if not finished.metrics:
        raise ExportError(f"{folder.path} has no finished trial to export")
    if len(finished.metrics) != summary.get("trials_finished"):
        raise ExportError(f"{folder.path}: history.csv holds {len(finished.metrics)} trials, summary.json counts "
                          f"{summary.get('trials_finished')}; the run is not as pyilc left it")
    return finished


def export_run(run_dir: Path | str, out_dir: Path | str | None = None) -> Export:
    """Export the run in ``run_dir`` into ``out_dir`` (default
    ``run_dir/export``): ``fmi2/`` and ``fmi3/`` ``LearnedController.fmu``,
    ``system.ssp`` and ``osp/``. Nothing is written when the run cannot be
    exported.

    Parameters
    ----------
    run_dir : str or Path
        A finished run folder (``pyilc run``, ``IlcRun``).
    out_dir : str or Path, optional
        Where to write (default ``run_dir/export``).

    Returns
    -------
    Export
        The FMUs by FMI version, the SSP and OSP files, the connections
        between controller and plant, and notes.

    Raises
    ------
    ExportError, ConfigError
        Not a finished run, or its plant FMU is not where its
        configuration says.

    Examples
    --------
    >>> import pyilc, tempfile
    >>> out = tempfile.mkdtemp()
    >>> _ = pyilc.IlcRun(pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}), out).run(progress=False, plots=False)
    >>> exported = pyilc.export_run(out)  # compiles the learned controller: a C compiler is needed
    >>> sorted(exported.fmus), exported.fmus[2].name, exported.connections[0]
    ([2, 3], 'LearnedController.fmu', ('controller', 'tau', 'plant', 'tau'))
    """
    run_dir = Path(run_dir)
    folder = RunFolder(run_dir)
    if not folder.config_path.exists():
        raise ExportError(f"{run_dir} is not a run folder: it has no config.toml")
    stored = folder.read_config()
    if stored.missing_keys:
        raise ExportError(f"{stored.incomplete(folder.config_path)}, so it no longer says which controller the run "
                          "learned")
    config = stored.config
    final = check_finished(folder, list(config.plant.tracked), has_input_limits(config),
                           config.settled_after_s).metrics[-1]
    if not Path(config.plant.fmu).exists():
        raise ExportError(f"the run's plant {config.plant.fmu} is not there (paths are relative to the folder "
                          "the run was started in)")
    recorded = stored.file_hashes.get("plant.fmu")
    if recorded is not None and recorded != file_hashes(config)["plant.fmu"]:
        raise ExportError(f"the run's plant {config.plant.fmu} has other contents than the FMU the run learned on; "
                          "the exported system would connect another plant")
    exogenous = config.plant.exogenous_series()
    facts = plant_facts(config, exogenous)
    controller, notes = controller_of(run_dir, config, facts, final, exogenous)
    return write_export(controller, config, facts, Path(out_dir) if out_dir is not None else run_dir / "export", notes)


def write_export(controller: LearnedController, config: RunConfig, facts: dict, out: Path,
                  notes: list[str]) -> Export:
    """The controller's FMUs and the system files that connect the configured plant to it, into ``out``."""
    plant = config.plant
    check_output_folder(out)
    numbers = len(controller.feedforward) * (len(controller.drives) + len(controller.tracked)
                                             + len(controller.exogenous))
    too_many = table_size_problem(numbers, f"the controller of {len(controller.feedforward):,} samples")
    if too_many:
        raise ExportError(f"{too_many}: export a run of a larger plant.step_size or a shorter plant.stop_time")
    version = int(float(facts[plant.inputs[0]].fmi_version))
    drive_names = [s.name for s in controller.drives] + [s.name for s in controller.exogenous]
    exogenous = {s.name: controller.exogenous_table[:, j] for j, s in enumerate(controller.exogenous)}
    parameters = plant_parameters(plant, facts, exogenous)
    if exogenous:
        notes.append(exogenous_note(plant, exogenous, "controller"))
    files = write_loop(lambda work: learned_controller_spec(controller, work), CONTROLLER, Path(plant.fmu), version,
                       drive_names, [s.name for s in controller.measures], parameters, plant.stop_time,
                       plant.step_size, "LearnedLoop", "RunParameters", out)
    return Export(files.fmus, files.ssp, files.osp, files.connections, notes + files.notes, delay=controller.delay)
