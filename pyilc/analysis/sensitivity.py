"""Sensitivity report: how the analysis of a law moves with the step size,
the number of modes, the reference, the arm's nonlinearities and any FMU
parameter.

One factor at a time around a base configuration: every variant is the base
with one of the step size, the FMU's ``n_modes``, the reference kind, the
FMU's ``hub_coulomb`` (Coulomb friction), its ``tau_max`` (motor torque
limit) or a parameter of ``--vary`` changed, and gets the full ``analysis.analyze`` (Markov parameters,
the paper's rho1/rho2, spectral radius and 2-norm of the trial map, the
frequency check, predicted errors per trial, the norm-optimal floor).

The analysis is linear: on a friction, torque-limit or other parameter's
variant it analyses the plant's linearisation at rest, which need not be
what the plant does when it moves. Those variants and the nominal one are
therefore also run on
the FMU itself (``rms_final_run``, the measured RMS error of the last trial),
so the report shows how far the linear predictions are off. A torque-limit
variant also gets the master's input limits at +-tau_max (when the base has
none), so that the identification pulses fit inside the motor's limit.

Changing the step keeps the law physically the same: its gains are per
second and its Q cut-off in Hz already, and the lead is kept in seconds
(``lead_samples`` scaled by the ratio of the steps). Each variant's analysis
is kept in ``variants/`` as it finishes, and reused by a re-run with the same
configuration.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ..convergence import largest_rise_after_trial_3, no_rise_after_trial_3
from ..errors import ConfigError, IdentificationError, RunStoppedError
from ..experiment.arm import ARM_SENSITIVITY, is_arm
from ..experiment.config import RunConfig, from_dict, validate, with_settings
from ..plant.description import declared_units, fmu_file, parameter_info
from ..run.history import final_settled_column, settled_column
from ..run.plots import save as save_figure, subplots, with_unit
from ..run.rundir import file_sha256
from ..run.runner import learn
from ..signals import SETTLED_AFTER_S, common_unit
from .analyze import Analysis, analyze

DEFAULT_STEP_SIZES = (1e-4, 2e-4, 0.5e-3, 1e-3, 2e-3, 5e-3)
DEFAULT_REFERENCES = ("sine", "smooth-sine")
ANALYSED_DIMENSIONS = ("step_size", "n_modes", "reference")
"""The dimensions whose variants are analysed only; every other is an FMU parameter's (``hub_coulomb``,
``tau_max``, ``--vary``), which may make the plant nonlinear: run on the FMU as well as analysed."""


def row_fields(settled_after_s: float = SETTLED_AFTER_S) -> tuple[str, ...]:
    """The figures of a report's row, ``sensitivity.csv``'s columns; the settled RMS ones from ``settled_after_s``
    (s) on."""
    return ("variant", "dimension", "value", "step_size", "n_modes", "reference", "lead_samples",
            "markov", "markov_estimated", "markov_hub", "rho1", "rho2", "spectral_radius", "two_norm",
            "max_frequency_gain", "failing_frequencies", "error_map_two_norm", "rms_first", "rms_final",
            "max_abs_final", final_settled_column(settled_after_s), "rms_min", "trial_of_min", "rises_after_trial_3",
            "largest_rise_after_trial_3", "floor_rms", "floor_" + settled_column("rms", settled_after_s),
            "rms_final_run", "refused")


@dataclass
class Variant:
    """The base configuration with one factor changed (``dimension`` is
    ``nominal`` for the base itself); ``n_modes`` is the number of modes its
    FMU runs with (None for an FMU without that parameter)."""

    dimension: str
    value: str
    config: RunConfig
    n_modes: int | None
    measured: bool = False
    """Whether the variant is also run on the FMU (a nonlinear variant, or the nominal one beside them)."""

    @property
    def name(self) -> str:
        return "nominal" if self.dimension == "nominal" else f"{self.dimension}={self.value}"


def _changed(base: RunConfig, settings: dict[str, Any]) -> RunConfig:
    """``base`` with the dotted ``settings``, validated."""
    return from_dict(with_settings(base.to_dict(), settings))


def at_step_size(base: RunConfig, h: float) -> RunConfig:
    """``base`` at step size h with the same law: the lead kept in seconds
    (gains are per second and the Q cut-off in Hz already).

    Raises
    ------
    ConfigError
        A step that is not positive, or does not give the lead a whole
        number of samples within 1 %.
    """
    if not h > 0:
        raise ConfigError(f"step size {h} s must be > 0")
    h0, lead0 = base.plant.step_size, base.law.lead_samples
    lead = lead0 * h0 / h
    if lead0 and abs(round(lead) - lead) > 0.01 * lead:
        raise ConfigError(f"step size {h} s makes the lead of {lead0 * h0} s {lead:.3g} samples, "
                          "not a whole number within 1 %")
    return _changed(base, {"plant.step_size": float(h), "law.lead_samples": round(lead)})


def one_at_a_time(base: RunConfig, step_sizes=DEFAULT_STEP_SIZES, n_modes=None,
                  references=DEFAULT_REFERENCES, notes: list[str] | None = None,
                  hub_coulomb=(), tau_max=(), vary: list[tuple[str, list[float]]] | tuple = ()) -> list[Variant]:
    """The nominal variant, then one per value of each dimension that differs
    from the base (the nominal row stands for the base's own value). The
    number of modes ``n_modes`` (None: the arm's, ``arm_dimension``), the
    Coulomb friction ``hub_coulomb`` (N.m) and the torque limit ``tau_max``
    (N.m) are the arm's parameters, and values given for them are refused
    on an FMU without the parameter, as ``vary``'s are (``vary`` lists any
    FMU parameters with their values, ``pyilc sensitivity --vary
    NAME=V1,V2``). A parameter's variants (friction,
    torque limit, ``vary``) are also run on the FMU, and with one the
    nominal variant is too (``Variant.measured``); ``notes`` gets a line for
    a variant that changes more than its parameter.

    Raises
    ------
    ConfigError
        A step that is not positive or does not give the base's lead a whole
        number of samples within 1 %, a number of modes or parameter value
        outside the FMU's declared range, a parameter of ``vary`` the FMU
        does not have, a value the configuration rejects, or nothing that
        differs from the base.
    """
    n_modes = arm_dimension(base, "n_modes", n_modes)
    variable = parameter_info(base.plant.fmu, "n_modes")  # its range, and the default the nominal runs with
    if "n_modes" in base.plant.parameters:
        nominal = int(base.plant.parameters["n_modes"])
    else:
        nominal = None if variable is None else int(variable.start)
    variants = [Variant("nominal", "", validate(base), nominal)]
    h0 = base.plant.step_size
    for h in step_sizes:
        if abs(h - h0) > 1e-12 * h0:
            variants.append(Variant("step_size", f"{h:g}", at_step_size(base, h), nominal))
    if n_modes and variable is None:
        raise ConfigError(f"--n-modes: FMU {base.plant.fmu} has no parameter n_modes (the arm's number of modes)")
    if n_modes:
        low = -math.inf if variable.min is None else variable.min
        high = math.inf if variable.max is None else variable.max
        for n in n_modes:
            if not low <= int(n) <= high:
                raise ConfigError(f"n_modes = {n} is outside the FMU's range [{low:g}, {high:g}]")
            if int(n) != nominal:
                variants.append(Variant("n_modes", str(int(n)), _changed(base, {"plant.parameters.n_modes": int(n)}),
                                        int(n)))
    for kind in references:
        if kind != base.reference.kind:
            variants.append(Variant("reference", kind, _changed(base, {"reference.kind": kind}), nominal))
    for flag, name, values in (("--hub-coulomb", "hub_coulomb", hub_coulomb), ("--tau-max", "tau_max", tau_max),
                               *((f"--vary {name}", name, values) for name, values in vary)):
        variants += _parameter_variants(base, name, values, nominal, notes, flag)
    if len(variants) == 1:
        raise ConfigError("nothing to vary: give a step size, number of modes, reference kind, friction, torque "
                          f"limit or parameter (--vary) that differs from the configuration's (h = {h0} s, n_modes = "
                          f"{nominal}, reference {base.reference.kind})")
    if any(v.measured for v in variants):
        variants[0].measured = True
    return variants


def arm_dimension(base: RunConfig, name: str, given: Any = None) -> Any:
    """The values of the arm's parameter ``name`` (``n_modes``, ``hub_coulomb``, ``tau_max``) to vary: ``given``
    unless it is None, else the arm's (``experiment.arm.ARM_SENSITIVITY``) where the base's FMU is the arm and
    none on another FMU."""
    if given is not None:
        return given
    return ARM_SENSITIVITY[name] if is_arm(base.plant.fmu) else ()


def _parameter_variants(base: RunConfig, name: str, values, n_modes: int | None, notes: list[str] | None,
                        flag: str) -> list[Variant]:
    """The variants with the FMU parameter ``name`` at each of ``values`` that differs from the base's, each run
    on the FMU as well; a parameter the FMU does not have is refused, naming the option that asked for it
    (``flag``). A torque limit ``tau_max`` limits the inputs too (a line in ``notes``)."""
    if not values:
        return []
    variable = parameter_info(base.plant.fmu, name)
    if variable is None:
        raise ConfigError(f"{flag}: FMU {base.plant.fmu} has no parameter {name}")
    unit = declared_units(base.plant.fmu, [name])[name]
    current = float(base.plant.parameters.get(name, variable.start or 0.0))
    low = -math.inf if variable.min is None else variable.min
    high = math.inf if variable.max is None else variable.max
    variants = []
    for value in values:
        value = float(value)
        if not low <= value <= high:
            raise ConfigError(f"{name} = {value:g}{' ' + unit if unit else ''} is outside the FMU's range "
                              f"[{low:g}, {high:g}]")
        if value == current:
            continue
        settings = {f"plant.parameters.{name}": value}
        if name == "tau_max" and value > 0 and base.plant.input_limits() is None:
            settings.update({"plant.input_min": -value, "plant.input_max": value})
            if notes is not None:
                notes.append(f"variant tau_max={value:g}: plant.input_min/max set to -+{value:g} N.m as well, so "
                             "that the identification pulses fit inside the motor's limit")
        variants.append(Variant(name, f"{value:g}", _changed(base, settings), n_modes, measured=True))
    return variants


def summarize(variant: Variant, analysis: Analysis | None, rms_final_run: float | None = None,
              refused: str | None = None) -> dict[str, Any]:
    """One row of the report from a variant's ``Analysis`` (and, for a
    variant run on the FMU, the measured RMS error of its last trial). For
    the angle-corrected law the trial-map figures are the worst over its
    frozen factors; fields that do not apply to the law are None, and so is
    every analysis field of a nonlinear variant whose identification was
    refused (``refused`` says why)."""
    config = variant.config
    if analysis is None:
        return {**dict.fromkeys(row_fields(config.settled_after_s)), "variant": variant.name,
                "dimension": variant.dimension, "value": variant.value, "step_size": config.plant.step_size,
                "n_modes": variant.n_modes, "reference": config.reference.kind, "lead_samples": config.law.lead_samples,
                "rms_final_run": rms_final_run, "refused": refused}
    output = variant.config.plant.tracked[0]
    predicted = analysis.predicted
    rms = [float(x) for x in predicted.rms_error]
    maps = analysis.trial_maps
    floor = analysis.norm_optimal_floor
    worst = (lambda key: max(getattr(m, key) for m in maps)) if maps else (lambda key: None)
    trial_of_min = min(range(len(rms)), key=rms.__getitem__)
    return {
        "variant": variant.name, "dimension": variant.dimension, "value": variant.value,
        "step_size": config.plant.step_size, "n_modes": variant.n_modes, "reference": config.reference.kind,
        "lead_samples": config.law.lead_samples,
        "markov": analysis.markov_parameter_velocity.get(output),
        "markov_estimated": analysis.markov_parameter_estimated.get(output),
        "markov_hub": analysis.markov_parameter_velocity.get("hub_angle"),
        "rho1": worst("rho1"), "rho2": worst("rho2"),
        "spectral_radius": worst("spectral_radius"), "two_norm": worst("two_norm"),
        "max_frequency_gain": max(max(m.frequency_check.gain) for m in maps) if maps else None,
        "failing_frequencies": sum(len(m.frequency_check.fails_at_hz) for m in maps) if maps else None,
        "error_map_two_norm": analysis.error_map_two_norm,
        "rms_first": rms[0], "rms_final": rms[-1],
        "max_abs_final": float(predicted.max_abs_error[-1]),
        final_settled_column(config.settled_after_s): float(predicted.rms_error_settled[-1]),
        "rms_min": rms[trial_of_min], "trial_of_min": trial_of_min + 1,
        "rises_after_trial_3": not no_rise_after_trial_3(rms),
        "largest_rise_after_trial_3": largest_rise_after_trial_3(rms),
        "floor_rms": floor.rms_error, "floor_" + settled_column("rms", config.settled_after_s): floor.rms_error_settled,
        "rms_final_run": rms_final_run, "refused": None,
    }


def _analysis_of(variant: Variant, out: Path, trials: int,
                 factors: tuple[float, ...]) -> tuple[Analysis | None, float | None, str | None]:
    """The variant's analysis, for a measured variant the RMS error of its
    last trial run on the FMU (None when the run diverged or its law could
    not be set up), and why the analysis was refused (a nonlinear variant
    whose identification is refused: the linearisation does not hold; None
    otherwise); from ``out/variants`` when a previous run did the same for
    the same configuration and FMU file with the same trials and factors."""
    fmu = file_sha256(fmu_file(variant.config.plant.fmu))
    key = {"config": variant.config.to_dict(), "fmu_sha256": fmu, "trials": trials, "factors": list(factors),
           "measured": variant.measured}
    path = out / "variants" / f"{variant.name}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        if kept.get("key") == json.loads(json.dumps(key)):
            analysis = kept["analysis"] and Analysis.from_dict(kept["analysis"])
            return analysis, kept.get("rms_final_run"), kept.get("refused")
    analysis, refused = None, None
    try:
        analysis = analyze(variant.config, trials=trials, factors=factors, cache_dir=out / "cache")
    except IdentificationError as exc:
        if variant.dimension in ANALYSED_DIMENSIONS:
            raise
        refused = str(exc)
    measured = _final_rms_run(variant.config, trials, out / "cache") if variant.measured else None
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"key": key, "analysis": analysis and analysis.to_dict(), "rms_final_run": measured,
                                "refused": refused}, indent=1))
    return analysis, measured, refused


def _final_rms_run(config: RunConfig, trials: int, cache_dir: Path) -> float | None:
    """The RMS error of trial ``trials`` of the configuration run on its FMU
    (None when a trial passes ``divergence_bound`` or the law's model is
    refused); the identification the analysis cached in ``cache_dir`` is
    reused."""
    try:
        return float(learn(config, trials, cache_dir).history.rms_error[-1])
    except (RunStoppedError, IdentificationError):
        return None


@dataclass
class SensitivityReport:
    """What ``run_sensitivity`` finds: one row per variant and the predicted
    RMS error of every trial of each variant it could analyse.

    Attributes
    ----------
    law : str
    trials : int
        The trials each prediction (and each run on the FMU) covers.
    factors : list of float
        The frozen angle factors the trial maps were analysed at.
    rows : list of dict
        Per variant, the figures of ``row_fields`` (None where one does not
        apply; every analysis figure None for a parameter's variant whose
        identification was refused, with the reason in ``refused``).
    predicted_rms : dict of str to list of float
        Each analysed variant's predicted RMS error per trial (the tracked
        outputs' unit).
    unit : str
        The tracked outputs' unit ("" when none or several).
    settled_after_s : float
        Where the rows' settled RMS starts, s (the configuration's).

    Examples
    --------
    >>> import pathlib, tempfile, pyilc
    >>> from pyilc.analysis.sensitivity import one_at_a_time, run_sensitivity
    >>> base = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 0.6}, "law": {"lead_samples": 100}})
    >>> variants = one_at_a_time(base, step_sizes=(), n_modes=(2,), references=())
    >>> report = run_sensitivity(variants, pathlib.Path(tempfile.mkdtemp()), trials=3, factors=(1.0,), plots=False)
    >>> [r["variant"] for r in report.rows], len(report.predicted_rms["n_modes=2"]), report.unit
    (['nominal', 'n_modes=2'], 3, 'rad')
    """

    law: str
    trials: int
    factors: list[float]
    rows: list[dict[str, Any]]
    predicted_rms: dict[str, list[float]]
    unit: str = ""
    settled_after_s: float = SETTLED_AFTER_S

    def to_dict(self) -> dict[str, Any]:
        """The JSON form, ``sensitivity.json``."""
        return {"law": self.law, "trials": self.trials, "factors": list(self.factors), "rows": self.rows,
                "predicted_rms": self.predicted_rms, "unit": self.unit, "settled_after_s": self.settled_after_s}

    def to_csv(self, path: Path) -> Path:
        """Every row with every figure (``row_fields``), ``sensitivity.csv``; returns ``path``."""
        with Path(path).open("w", newline="") as f:
            writer = csv.DictWriter(f, row_fields(self.settled_after_s))
            writer.writeheader()
            writer.writerows(self.rows)
        return Path(path)

    def markdown(self) -> str:
        """The main columns as a Markdown table (``sensitivity.md``)."""
        return markdown_table(self.rows, self.unit, self.settled_after_s)

    def plot(self):
        """One column per varied dimension, a matplotlib ``Figure`` (``sensitivity.png``): above, the predicted
        RMS error per trial of each variant (dotted: its norm-optimal floor); below, its ratio to the nominal
        variant's, where the differences show. The nominal variant is the black dashed line; a cross at the last
        trial is the RMS error a parameter's variant gave when run on the FMU."""
        rows, curves = self.rows, self.predicted_rms
        nominal = next(r for r in rows if r["dimension"] == "nominal")
        reference = curves[nominal["variant"]]
        dimensions = [d for d in dict.fromkeys([*ANALYSED_DIMENSIONS, *(r["dimension"] for r in rows)])
                      if d != "nominal" and any(r["dimension"] == d and r["variant"] in curves for r in rows)]
        columns = max(len(dimensions), 1)
        fig, axes = subplots(2, columns, figsize=(4.6 * columns, 7), sharex=True, sharey="row", squeeze=False)
        titles = {"step_size": "step size h / s", "n_modes": "number of modes", "reference": "reference",
                  "hub_coulomb": "Coulomb friction / N.m", "tau_max": "torque limit / N.m"}
        for column, dimension in enumerate(dimensions):
            top, bottom = axes[0][column], axes[1][column]
            for row in [r for r in rows if r["dimension"] == dimension and r["variant"] in curves] + [nominal]:
                rms = curves[row["variant"]]
                trials = range(1, len(rms) + 1)
                style = dict(color="k", ls="--", zorder=3) if row is nominal else dict(marker="o", ms=2.5)
                label = f"{row.get(dimension, row['value'])}" + (" (nominal)" if row is nominal else "")
                line, = top.semilogy(trials, rms, label=label, **style)
                top.axhline(row["floor_rms"], color=line.get_color(), ls=":", lw=1)
                if row.get("rms_final_run") is not None and dimension not in ANALYSED_DIMENSIONS:
                    top.plot([len(rms)], [row["rms_final_run"]], "x", color=line.get_color(), ms=8, mew=2)
                bottom.plot(trials, [a / b for a, b in zip(rms, reference)], **style)
            top.set_title(titles.get(dimension, dimension))
            top.legend(fontsize=8)
            bottom.set_xlabel("trial")
            for ax in (top, bottom):
                ax.grid(True, which="both", alpha=0.3)
        axes[0][0].set_ylabel(with_unit("predicted RMS error", self.unit))
        axes[1][0].set_ylabel("RMS error / nominal's")
        fig.suptitle(f"{self.law}: sensitivity of the prediction (dotted: norm-optimal floor)", fontsize=10)
        return fig


def run_sensitivity(variants: list[Variant], out: Path, trials: int, factors: tuple[float, ...] = (0.5, 1.0, 2.0),
                    progress: bool = False, plots: bool = True) -> SensitivityReport:
    """Analyse every variant and write ``out/sensitivity.csv``,
    ``sensitivity.json``, ``sensitivity.md`` and (with ``plots``)
    ``sensitivity.png``; ``progress`` shows a progress bar on a terminal.

    Parameters
    ----------
    variants : list of Variant
        The nominal variant first (``one_at_a_time``).
    out : Path
        The report's folder; each variant's analysis is kept in
        ``out/variants/`` as it finishes and reused by a re-run.
    trials : int
        Trials each prediction, and each run on the FMU, covers.
    factors : tuple of float
        The frozen angle factors to analyse the trial maps at.
    progress, plots : bool

    Returns
    -------
    SensitivityReport
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves, analyses = [], {}, []
    bar = tqdm(variants, unit="variant", desc="sensitivity", leave=False, disable=not progress or None)
    for variant in bar:
        bar.set_postfix_str(variant.name)
        analysis, measured, refused = _analysis_of(variant, out, trials, factors)
        rows.append(summarize(variant, analysis, measured, refused))
        if analysis is not None:
            analyses.append(analysis)
            curves[variant.name] = [float(x) for x in analysis.predicted.rms_error]
    report = SensitivityReport(variants[0].config.law.name, trials, list(factors), rows, curves,
                               common_unit(analyses[0].units, analyses[0].outputs), variants[0].config.settled_after_s)
    report.to_csv(out / "sensitivity.csv")
    (out / "sensitivity.json").write_text(json.dumps(report.to_dict(), indent=2))
    (out / "sensitivity.md").write_text(report.markdown())
    if plots:
        save_figure(report.plot(), out / "sensitivity.png")
    return report


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def markdown_table(rows: list[dict[str, Any]], unit: str = "", settled_after_s: float = SETTLED_AFTER_S) -> str:
    """The report's main columns as a Markdown table; the final RMS also as a
    ratio to the nominal variant's; ``unit`` is the tracked outputs',
    ``settled_after_s`` (s) where the rows' settled RMS starts."""
    nominal = next(r for r in rows if r["dimension"] == "nominal")
    unit = f" / {unit}" if unit else ""
    columns = [("variant", "variant"), ("markov", "CB"), ("markov_estimated", "2 g[1]/h^2"), ("rho2", "paper rho2"),
               ("spectral_radius", "spectral radius"), ("two_norm", "2-norm"),
               ("max_frequency_gain", r"max \|T(f)\|"), ("rms_first", f"RMS trial 1{unit}"),
               ("rms_final", f"RMS final{unit}"), ("ratio", "final / nominal"),
               (final_settled_column(settled_after_s), f"final RMS after {settled_after_s:g} s{unit}"),
               ("largest_rise_after_trial_3", "largest rise after trial 3"),
               ("floor_rms", f"norm-optimal floor{unit}")]
    if any(r["rms_final_run"] is not None for r in rows):
        columns.append(("rms_final_run", f"RMS final, run on the FMU{unit}"))
    if any(r["refused"] for r in rows):
        columns.append(("refused", "analysis refused"))
    percent = {"largest_rise_after_trial_3"}
    lines = ["| " + " | ".join(title for _, title in columns) + " |", "|" + " --- |" * len(columns)]
    for row in rows:
        values = {**row, "ratio": None if row["rms_final"] is None else row["rms_final"] / nominal["rms_final"]}
        lines.append("| " + " | ".join((f"{100 * values[key]:.2g} %" if values[key] else "none") if key in percent
                                       else _fmt(values[key]) for key, _ in columns) + " |")
    return "\n".join(lines) + "\n"
