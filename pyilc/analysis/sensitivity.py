"""Sensitivity report: how the analysis of a law moves with the step size,
the number of modes and the reference.

One factor at a time around a base configuration: every variant is the base
with one of the step size, the FMU's ``n_modes`` or the reference kind
changed, and gets the full ``analysis.analyze`` (Markov parameters, the
paper's rho1/rho2, spectral radius and 2-norm of the trial map, the
frequency check, predicted errors per trial, the norm-optimal floor).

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
from ..errors import ConfigError
from ..experiment.config import RunConfig, from_dict, validate, with_settings
from ..plant.fmu import fmu_file, parameter_info
from ..run.plots import plot_sensitivity
from ..run.rundir import file_sha256
from ..signals import common_unit
from .analyze import Analysis, analyze

DEFAULT_STEP_SIZES = (1e-4, 2e-4, 0.5e-3, 1e-3, 2e-3, 5e-3)
DEFAULT_N_MODES = (1, 2, 3, 4, 5)
DEFAULT_REFERENCES = ("sine", "smooth-sine")
ROW_FIELDS = ("variant", "dimension", "value", "step_size", "n_modes", "reference", "lead_samples",
              "markov", "markov_estimated", "markov_hub", "rho1", "rho2", "spectral_radius", "two_norm",
              "max_frequency_gain", "failing_frequencies", "error_map_two_norm", "rms_first", "rms_final", "max_abs_final",
              "rms_after_0.5s_final", "rms_min", "trial_of_min", "rises_after_trial_3", "largest_rise_after_trial_3",
              "floor_rms", "floor_rms_after_0.5s")


@dataclass
class Variant:
    """The base configuration with one factor changed (``dimension`` is
    ``nominal`` for the base itself); ``n_modes`` is the number of modes its
    FMU runs with (None for an FMU without that parameter)."""

    dimension: str
    value: str
    config: RunConfig
    n_modes: int | None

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


def one_at_a_time(base: RunConfig, step_sizes=DEFAULT_STEP_SIZES, n_modes=DEFAULT_N_MODES,
                  references=DEFAULT_REFERENCES, notes: list[str] | None = None) -> list[Variant]:
    """The nominal variant, then one per value of each dimension that differs
    from the base (the nominal row stands for the base's own value). The
    number of modes is varied only on an FMU with a parameter ``n_modes``
    (the arm); otherwise it is left out with a line in ``notes``.

    Raises
    ------
    ConfigError
        A step that is not positive or does not give the base's lead a whole
        number of samples within 1 %, a number of modes outside the FMU's
        range, a value the configuration rejects, or nothing that differs
        from the base.
    """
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
        if notes is not None:
            notes.append(f"FMU {base.plant.fmu} has no parameter n_modes: the number of modes is not varied")
        n_modes = ()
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
    if len(variants) == 1:
        raise ConfigError("nothing to vary: give a step size, number of modes or reference kind that differs "
                          f"from the configuration's (h = {h0} s, n_modes = {nominal}, "
                          f"reference {base.reference.kind})")
    return variants


def summarize(variant: Variant, analysis: Analysis) -> dict[str, Any]:
    """One row of the report from a variant's ``Analysis``. For the
    angle-corrected law the trial-map figures are the worst over its frozen
    factors; fields that do not apply to the law are None."""
    output = variant.config.plant.tracked[0]
    predicted = analysis.predicted
    rms = [float(x) for x in predicted.rms_error]
    maps = analysis.trial_maps
    floor = analysis.norm_optimal_floor
    worst = (lambda key: max(getattr(m, key) for m in maps)) if maps else (lambda key: None)
    trial_of_min = min(range(len(rms)), key=rms.__getitem__)
    config = variant.config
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
        "rms_after_0.5s_final": float(predicted.rms_error_after_half_s[-1]),
        "rms_min": rms[trial_of_min], "trial_of_min": trial_of_min + 1,
        "rises_after_trial_3": not no_rise_after_trial_3(rms),
        "largest_rise_after_trial_3": largest_rise_after_trial_3(rms),
        "floor_rms": floor.rms_error, "floor_rms_after_0.5s": floor.rms_error_after_half_s,
    }


def _analysis_of(variant: Variant, out: Path, trials: int, factors: tuple[float, ...]) -> Analysis:
    """The variant's analysis, from ``out/variants`` when a previous run
    analysed the same configuration and FMU file with the same trials and
    factors."""
    fmu = file_sha256(fmu_file(variant.config.plant.fmu))
    key = {"config": variant.config.to_dict(), "fmu_sha256": fmu, "trials": trials, "factors": list(factors)}
    path = out / "variants" / f"{variant.name}.json"
    if path.exists():
        kept = json.loads(path.read_text())
        if kept.get("key") == json.loads(json.dumps(key)):
            return Analysis.from_dict(kept["analysis"])
    analysis = analyze(variant.config, trials=trials, factors=factors, cache_dir=out / "cache")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"key": key, "analysis": analysis.to_dict()}, indent=1))
    return analysis


def run_sensitivity(variants: list[Variant], out: Path, trials: int, factors: tuple[float, ...] = (0.5, 1.0, 2.0),
                    progress: bool = False) -> dict:
    """Analyse every variant and write ``out/sensitivity.csv``,
    ``sensitivity.json``, ``sensitivity.md`` and ``sensitivity.png``.
    Returns the JSON-ready report: the rows and the predicted RMS per trial
    of every variant; ``progress`` shows a progress bar on a terminal."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves, analyses = [], {}, []
    bar = tqdm(variants, unit="variant", desc="sensitivity", leave=False, disable=not progress or None)
    for variant in bar:
        bar.set_postfix_str(variant.name)
        analysis = _analysis_of(variant, out, trials, factors)
        analyses.append(analysis)
        rows.append(summarize(variant, analysis))
        curves[variant.name] = [float(x) for x in analysis.predicted.rms_error]
    with (out / "sensitivity.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, ROW_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    result = {"law": variants[0].config.law.name, "trials": trials, "factors": list(factors), "rows": rows,
              "predicted_rms": curves, "unit": common_unit(analyses[0].units, analyses[0].outputs)}
    (out / "sensitivity.json").write_text(json.dumps(result, indent=2))
    (out / "sensitivity.md").write_text(markdown_table(rows, result["unit"]))
    plot_sensitivity(result, out / "sensitivity.png")
    return result


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def markdown_table(rows: list[dict[str, Any]], unit: str = "") -> str:
    """The report's main columns as a Markdown table; the final RMS also as a
    ratio to the nominal variant's; ``unit`` is the tracked outputs'."""
    nominal = next(r for r in rows if r["dimension"] == "nominal")
    unit = f" / {unit}" if unit else ""
    columns = [("variant", "variant"), ("markov", "CB"), ("markov_estimated", "2 g[1]/h^2"), ("rho2", "paper rho2"),
               ("spectral_radius", "spectral radius"), ("two_norm", "2-norm"),
               ("max_frequency_gain", r"max \|T(f)\|"), ("rms_first", f"RMS trial 1{unit}"),
               ("rms_final", f"RMS final{unit}"), ("ratio", "final / nominal"),
               ("rms_after_0.5s_final", f"final RMS after 0.5 s{unit}"),
               ("largest_rise_after_trial_3", "largest rise after trial 3"),
               ("floor_rms", f"norm-optimal floor{unit}")]
    percent = {"largest_rise_after_trial_3"}
    lines = ["| " + " | ".join(title for _, title in columns) + " |", "|" + " --- |" * len(columns)]
    for row in rows:
        values = {**row, "ratio": row["rms_final"] / nominal["rms_final"]}
        lines.append("| " + " | ".join((f"{100 * values[key]:.2g} %" if values[key] else "none") if key in percent
                                       else _fmt(values[key]) for key, _ in columns) + " |")
    return "\n".join(lines) + "\n"
