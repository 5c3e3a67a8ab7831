"""The sensitivity report: its variants, its numbers against independent
facts of the plant and the law, its files and its resume."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import pyilc.analysis.analyze as an
import pyilc.analysis.sensitivity as sens
from pyilc.experiment import config as cfgmod
from pyilc.cli import main
from pyilc.experiment.config import RunConfig
from pyilc.errors import ConfigError
from pyilc.run.runner import learn


def base(fmu, step_size: float = 1e-3, lead_samples: int = 100, stop_time: float = 0.6) -> RunConfig:
    c = RunConfig()
    c.plant.fmu = str(fmu)
    c.plant.step_size, c.plant.stop_time = step_size, stop_time
    c.law.lead_samples = lead_samples
    c.trials = 6
    return cfgmod.validate(c)


def test_variants_change_one_factor_and_keep_the_lead_in_seconds(fmus):
    variants = sens.one_at_a_time(base(fmus[2]), step_sizes=(5e-4, 1e-3, 4e-3), n_modes=(2, 3, 5),
                                  references=("sine", "smooth-sine"))
    assert [v.name for v in variants] == ["nominal", "step_size=0.0005", "step_size=0.004", "n_modes=2",
                                          "n_modes=5", "reference=smooth-sine"]
    by_name = {v.name: v.config for v in variants}
    assert by_name["step_size=0.0005"].law.lead_samples == 200
    assert by_name["step_size=0.004"].law.lead_samples == 25
    assert by_name["n_modes=5"].plant.parameters == {"n_modes": 5}
    assert by_name["reference=smooth-sine"].reference.kind == "smooth-sine"
    nominal = by_name["nominal"]
    assert (nominal.plant.step_size, nominal.law.lead_samples, nominal.plant.parameters) == (1e-3, 100, {})


def test_a_step_that_splits_the_lead_is_refused_with_the_numbers(fmus):
    with pytest.raises(ConfigError, match=r"step size 0.003 s makes the lead of 0.01 s 3.33 samples"):
        sens.one_at_a_time(base(fmus[2], lead_samples=10), step_sizes=(3e-3,), n_modes=(), references=())


@pytest.fixture(scope="module")
def report(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("sensitivity")
    variants = sens.one_at_a_time(base(fmus[2]), step_sizes=(1e-3, 2e-3, 4e-3), n_modes=(1, 2),
                                  references=("smooth-sine",))
    return variants, out, sens.run_sensitivity(variants, out, trials=6, factors=(1.0,))


def rows_by_name(report) -> dict[str, dict]:
    return {r["variant"]: r for r in report[2].rows}


def test_each_row_is_the_analysis_of_its_variant(report):
    variants, _, result = report
    variant = next(v for v in variants if v.name == "n_modes=2")
    direct = an.analyze(variant.config, trials=6, factors=(1.0,))
    row = rows_by_name(report)["n_modes=2"]
    assert row["rms_final"] == pytest.approx(direct.predicted.rms_error[-1], rel=1e-12)
    assert row["spectral_radius"] == pytest.approx(direct.trial_maps[0].spectral_radius, rel=1e-9)
    assert row["floor_rms"] == pytest.approx(direct.norm_optimal_floor.rms_error, rel=1e-12)
    assert result.predicted_rms["n_modes=2"] == pytest.approx(list(direct.predicted.rms_error), rel=1e-12)


def test_the_reference_moves_the_predictions_but_not_the_trial_map(report):
    rows = rows_by_name(report)
    nominal, smooth = rows["nominal"], rows["reference=smooth-sine"]
    for key in ("markov", "markov_hub", "rho1", "rho2", "spectral_radius", "two_norm", "max_frequency_gain"):
        assert smooth[key] == pytest.approx(nominal[key], rel=1e-9), key
    assert abs(smooth["rms_first"] - nominal["rms_first"]) > 1e-3 * nominal["rms_first"]
    assert smooth["floor_rms"] < nominal["floor_rms"]  # a start from rest can be followed


def test_markov_parameters_follow_the_physics(report, fmus):
    rows = rows_by_name(report)
    j_hub = 0.17  # kg.m2, the FMU's default
    # collocated: the hub's first Markov parameter tends to 1/J_hub from below as modes are added (the
    # link's inertia the truncated modes miss weighs on the hub), and holds at every step size
    hub = [rows[name]["markov_hub"] for name in ("n_modes=1", "n_modes=2", "nominal")]
    assert hub == sorted(hub) and hub[-1] < 1 / j_hub
    for name in ("nominal", "step_size=0.002", "step_size=0.004"):
        assert rows[name]["markov_hub"] == pytest.approx(1 / j_hub, rel=1e-3), name
    # the tip's changes sign with the number of modes (1: rigid-like, 2: non-minimum-phase)
    assert rows["n_modes=1"]["markov"] > 0 > rows["n_modes=2"]["markov"]
    # the FMU's exact CB (modal data; 1.546 and 0.0529 for 1 and 3 modes), the same at every step,
    # beside the sampled estimate 2 g[1] / h^2, which is not
    assert rows["n_modes=1"]["markov"] == pytest.approx(1.546, rel=1e-3)
    assert rows["nominal"]["markov"] == pytest.approx(0.0529, rel=1e-3)
    assert rows["step_size=0.004"]["markov"] == rows["nominal"]["markov"]
    assert rows["step_size=0.004"]["markov_estimated"] != pytest.approx(rows["nominal"]["markov_estimated"],
                                                                            rel=1e-3)


def test_the_prediction_converges_as_the_step_shrinks(report):
    rows = rows_by_name(report)
    r1, r2, r4 = (rows[name]["rms_final"] for name in ("nominal", "step_size=0.002", "step_size=0.004"))
    assert abs(r2 - r1) < abs(r4 - r2)


def test_report_files(report):
    variants, out, result = report
    with (out / "sensitivity.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["variant"] for r in rows] == [v.name for v in variants]
    assert list(rows[0]) == list(sens.row_fields())
    assert json.loads((out / "sensitivity.json").read_text())["rows"] == json.loads(json.dumps(result.rows))
    table = (out / "sensitivity.md").read_text().splitlines()
    assert len(table) == 2 + len(variants) and all(line.count(" | ") == 12 for line in table if "---" not in line)
    assert (out / "sensitivity.png").stat().st_size > 10_000


def test_a_rerun_reuses_every_finished_variant(report, monkeypatch):
    variants, out, result = report

    def must_not_run(*args, **kwargs):
        raise AssertionError("re-analysed a finished variant")
    monkeypatch.setattr(sens, "analyze", must_not_run)
    again = sens.run_sensitivity(variants, out, trials=6, factors=(1.0,))
    assert again.rows == result.rows
    with pytest.raises(AssertionError, match="re-analysed"):  # other trials: not the same analysis
        sens.run_sensitivity(variants[:1], out, trials=5, factors=(1.0,))


def test_cli_refuses_unknown_references_and_bad_lists(fmus, tmp_path, capsys):
    args = ["sensitivity", "--fmu", str(fmus[2]), "--out", str(tmp_path)]
    assert main(args + ["--references", "sine,square"]) == 2
    assert "--references: unknown name(s) square; known: sine, smooth-sine" in capsys.readouterr().err
    assert main(args + ["--factors", "1,2.5"]) == 2
    assert "angle factors [1.0, 2.5] must be one or more values of 1 + cos b, in [0, 2]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(args + ["--n-modes", "2,three"])
    assert "'2,three' is not a comma-separated list of integers" in capsys.readouterr().err


def test_cli_writes_the_report(fmus, tmp_path, capsys):
    config = tmp_path / "short.toml"
    config.write_text("trials = 3\n[plant]\nstop_time = 0.3\nstep_size = 0.005\n[law]\nlead_samples = 10\n")
    code = main(["sensitivity", "--config", str(config), "--fmu", str(fmus[3]), "--step-sizes", "0.01",
                 "--n-modes", "", "--references", "", "--factors", "1", "--quiet", "--out", str(tmp_path / "s")])
    assert code == 0
    printed = capsys.readouterr().out
    assert "| nominal |" in printed and "| step_size=0.01 |" in printed and "| tau_max=0.4 |" in printed
    rows = {r["variant"]: r for r in csv.DictReader((tmp_path / "s" / "sensitivity.csv").open())}
    assert list(rows) == ["nominal", "step_size=0.01", "hub_coulomb=0.05", "tau_max=0.4"]  # the CLI's defaults
    analysed = [r for r in rows.values() if not r["refused"]]
    assert np.isfinite([float(r["rms_final"]) for r in analysed]).all() and len(analysed) >= 3
    assert all(float(rows[name]["rms_final_run"]) > 0 for name in ("nominal", "hub_coulomb=0.05", "tau_max=0.4"))


@pytest.mark.parametrize("kwargs, message", [
    (dict(step_sizes=(0.0,)), r"step size 0.0 s must be > 0"),
    (dict(n_modes=(9,)), r"n_modes = 9 is outside the FMU's range \[1, 8\]"),
    (dict(step_sizes=(1e-3,), n_modes=(3,), references=("sine",)),
     r"nothing to vary: .* \(h = 0.001 s, n_modes = 3, reference sine\)"),
], ids=["step", "modes", "nothing"])
def test_bad_variants_are_refused_before_any_analysis(fmus, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        sens.one_at_a_time(base(fmus[2]), **{"step_sizes": (), "n_modes": (), "references": (), **kwargs})


def test_friction_and_torque_limit_variants_are_analysed_and_run_on_the_fmu(fmus, tmp_path):
    """A friction and a torque-limit variant: the latter with the master's limits at +-tau_max (the pulses fit
    the motor), both and the nominal run on the FMU; their measured final RMS is a run's own, done here."""
    notes = []
    variants = sens.one_at_a_time(base(fmus[2]), step_sizes=(), n_modes=(), references=(), notes=notes,
                                  hub_coulomb=(0.0, 0.05), tau_max=(0.4,))
    assert [(v.name, v.measured) for v in variants] == [("nominal", True), ("hub_coulomb=0.05", True),
                                                         ("tau_max=0.4", True)]
    limited = variants[2].config.plant
    assert limited.parameters == {"tau_max": 0.4} and [list(x) for x in limited.input_limits()] == [[-0.4], [0.4]]
    assert variants[1].config.plant.parameters == {"hub_coulomb": 0.05} and variants[1].config.plant.input_limits() is None
    assert notes == ["variant tau_max=0.4: plant.input_min/max set to -+0.4 N.m as well, so that the "
                     "identification pulses fit inside the motor's limit"]
    result = sens.run_sensitivity(variants, tmp_path, trials=4, factors=(1.0,))
    rows = {r["variant"]: r for r in result.rows}
    for variant in variants:
        assert rows[variant.name]["rms_final_run"] == learn(variant.config, 4).history.rms_error[-1]
    assert rows["hub_coulomb=0.05"]["rms_final_run"] != rows["nominal"]["rms_final_run"]
    assert "RMS final, run on the FMU" in (tmp_path / "sensitivity.md").read_text()


def test_a_negative_friction_variant_is_refused_before_any_analysis(fmus):
    with pytest.raises(ConfigError, match=r"hub_coulomb = -0.1 N.m is outside the FMU's range \[0, 1e\+06\]"):
        sens.one_at_a_time(base(fmus[2]), step_sizes=(), n_modes=(), references=(), hub_coulomb=(-0.1,))


def test_a_nonlinear_variant_whose_identification_is_refused_is_still_run(fmus, tmp_path):
    """At 5 ms a 1 N.m pulse turns the hub past the friction's tanh: superposition fails, the variant's analysis
    is refused with the reason in its row, and the run on the FMU is still reported."""
    config = base(fmus[2], step_size=5e-3, lead_samples=20)
    variants = sens.one_at_a_time(config, step_sizes=(), n_modes=(), references=(), hub_coulomb=(0.05,))
    result = sens.run_sensitivity(variants, tmp_path, trials=3, factors=(1.0,))
    row = {r["variant"]: r for r in result.rows}["hub_coulomb=0.05"]
    assert row["spectral_radius"] is None and "differ by" in row["refused"] and row["rms_final_run"] > 0
    assert "hub_coulomb=0.05" not in result.predicted_rms and (tmp_path / "sensitivity.png").stat().st_size


def test_any_parameter_is_varied_with_vary_and_run_on_the_fmu(fmus, tmp_path):
    """``--vary NAME=V1,V2`` as tune has it: the tip mass's variants are analysed and run on the FMU, their row
    names the parameter, and the nominal variant is run too; a parameter the FMU lacks, or a value outside its
    declared range, is refused naming it."""
    config = base(fmus[2])
    variants = sens.one_at_a_time(config, step_sizes=(), n_modes=(), references=(), vary=[("m_tip", [0.1, 0.3])])
    assert [(v.name, v.measured) for v in variants] == [("nominal", True), ("m_tip=0.3", True)]  # 0.1 is nominal
    assert variants[1].config.plant.parameters == {"m_tip": 0.3}
    result = sens.run_sensitivity(variants, tmp_path, trials=3, factors=(1.0,), plots=False)
    rows = {r["variant"]: r for r in result.rows}
    assert rows["m_tip=0.3"]["dimension"] == "m_tip"
    assert rows["m_tip=0.3"]["rms_final_run"] == learn(variants[1].config, 3).history.rms_error[-1]
    assert rows["m_tip=0.3"]["rms_final_run"] != rows["nominal"]["rms_final_run"]
    figure = result.plot()  # the report draws itself: the parameter's column, its run on the FMU as a cross
    top = figure.axes[0]
    assert top.get_title() == "m_tip" and [line.get_label() for line in top.lines][:1] == ["0.3"]
    assert any(list(line.get_ydata()) == [rows["m_tip=0.3"]["rms_final_run"]] for line in top.lines)
    with pytest.raises(ConfigError, match=r"^--vary no_such: FMU .* has no parameter no_such$"):
        sens.one_at_a_time(config, step_sizes=(), n_modes=(), references=(), vary=[("no_such", [1.0])])
    with pytest.raises(ConfigError, match=r"^m_tip = -1 kg is outside the FMU's range \[0, 1e\+06\]$"):
        sens.one_at_a_time(config, step_sizes=(), n_modes=(), references=(), vary=[("m_tip", [-1.0])])


def test_the_arms_own_parameters_are_varied_by_default_on_the_arm_only(fmus, foreign_fmus):
    """The number of modes, the friction and the torque limit are the arm's parameters: varied by default on the
    arm (its ARM_SENSITIVITY values), on no other FMU, and as given where given ('' gives none)."""
    from pyilc.experiment.arm import ARM_SENSITIVITY
    arm = base(fmus[2])
    other = cfgmod.from_dict({"plant": {"fmu": str(foreign_fmus["msd"]), "inputs": ["F"], "outputs": ["x"]}})
    assert ARM_SENSITIVITY == {"n_modes": (1, 2, 3, 4, 5), "hub_coulomb": (0.05,), "tau_max": (0.4,)}
    for name, values in ARM_SENSITIVITY.items():
        assert sens.arm_dimension(arm, name) == values and sens.arm_dimension(other, name) == ()
        assert sens.arm_dimension(arm, name, []) == [] and sens.arm_dimension(other, name, [2]) == [2]
    variants = sens.one_at_a_time(arm, step_sizes=(), references=())
    assert [v.name for v in variants] == ["nominal", "n_modes=1", "n_modes=2", "n_modes=4", "n_modes=5"]
    with pytest.raises(ConfigError, match=r"^--n-modes: FMU .*MassSpringDamper.fmu has no parameter n_modes"):
        sens.one_at_a_time(other, step_sizes=(), n_modes=(2,), references=())
    with pytest.raises(ConfigError, match=r"^--tau-max: FMU .*MassSpringDamper.fmu has no parameter tau_max$"):
        sens.one_at_a_time(other, step_sizes=(), n_modes=(), references=(), tau_max=(0.4,))
