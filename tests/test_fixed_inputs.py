"""``plant.fixed_inputs``: inputs the law does not drive, held at an
operating point in every trial (issue 23, item 1). On the arm, a constant
load on ``tau_dist``: checked against fmpy's own simulation of the FMU with
that start value, equal in both trial loops and both rewinds, learned
through, carried into the exported system, and refused where it cannot be."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu

from pyilc.cli import main
from pyilc.experiment.config import ConfigError, from_dict
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.run.runner import IlcRun

LOAD = 0.02  # N.m on the hub: the arm turns away under it (no spring at the hub)


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("rewind", ["state", "reset"])
def test_a_held_input_is_the_fmus_response_to_that_start_value_in_every_trial(fmu, loop, rewind):
    options = PlantOptions(step_size=1e-3, stop_time=1.0, inputs=("tau",), tracked=("tip_angle", "hub_angle"), record=(),
                           fixed_inputs={"tau_dist": LOAD}, disturbance="", rewind=rewind, loop=loop)
    reference = simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, step_size=1e-3,
                             start_values={"tau_dist": LOAD}, output=["tip_angle", "hub_angle"])
    with FmuPlant(fmu, options) as plant:
        first = plant.run_trial(np.zeros((1001, 1)))
        second = plant.run_trial(np.zeros((1001, 1)))
    np.testing.assert_array_equal(first.outputs, second.outputs)  # restored by the rewind
    np.testing.assert_allclose(first.outputs[:, 0], reference["tip_angle"], rtol=0, atol=1e-12)
    assert first.outputs[-1, 1] > 0.01  # it does turn the hub: a held 0 would not


def test_both_loops_give_the_same_bits_with_a_held_input(fmus):
    runs = []
    for loop in ("compiled", "python"):
        options = PlantOptions(step_size=1e-3, stop_time=0.5, inputs=("tau",), tracked=("tip_angle",), record=(),
                               fixed_inputs={"tau_dist": LOAD}, disturbance="", loop=loop)
        with FmuPlant(fmus[2], options) as plant:
            runs.append(plant.run_trial(np.full((501, 1), 0.1)).outputs)
    np.testing.assert_array_equal(*runs)


def test_the_law_learns_the_path_against_a_held_load(fmus, tmp_path):
    data = {"trials": 12, "plant": {"fmu": str(fmus[2]), "fixed_inputs": {"tau_dist": LOAD}}}
    loaded = IlcRun(from_dict(data), tmp_path / "loaded").run(progress=False)
    free = IlcRun(from_dict({**data, "plant": {"fmu": str(fmus[2])}}), tmp_path / "free").run(progress=False)
    assert loaded.metrics[0].rms_error != free.metrics[0].rms_error  # the load is felt
    assert loaded.metrics[-1].rms_error < loaded.metrics[0].rms_error / 5
    assert "fixed_inputs = { tau_dist = 0.02 }" in (tmp_path / "loaded" / "config.toml").read_text()


def test_the_command_line_holds_an_input_and_the_export_carries_it(fmus, tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--fmu", str(fmus[2]), "--fix", f"tau_dist={LOAD}", "--trials", "2", "--quiet",
                 "--out", str(out)]) == 0
    from pyilc.export.run_export import export_run
    export = export_run(out)
    with zipfile.ZipFile(export.ssp) as ssp:
        ssv = ssp.read("resources/RunParameters.ssv").decode()
    assert 'name="plant.tau_dist"' in ssv and f'value="{LOAD}"' in ssv, ssv


@pytest.mark.parametrize("fixed,expected", [
    ({"tau": 0.1}, "plant.fixed_inputs tau is also in plant.inputs"),
    ({"tau_dist": float("nan")}, "plant.fixed_inputs.tau_dist = nan must be a finite number"),
])
def test_a_held_input_that_cannot_be_is_refused_by_the_configuration(fixed, expected):
    with pytest.raises(ConfigError, match=expected):
        from_dict({"plant": {"fixed_inputs": fixed}})


def test_a_held_disturbance_input_that_the_disturbance_drives_is_refused():
    with pytest.raises(ConfigError, match="plant.fixed_inputs tau_dist is also plant.disturbance"):
        from_dict({"disturbance_amplitude": 0.01, "plant": {"fixed_inputs": {"tau_dist": 0.0}}})


@pytest.mark.parametrize("name,expected", [("m_tip", "has causality parameter, not input"),
                                           ("tip_angle", "has causality output, not input"),
                                           ("p_supply", "has no fixed input 'p_supply'; its inputs: tau, tau_dist")])
def test_a_held_name_that_is_not_an_input_is_refused_before_anything_is_written(fmus, tmp_path, capsys, name,
                                                                                 expected):
    assert main(["run", "--fmu", str(fmus[2]), "--fix", f"{name}=1", "--quiet", "--out", str(tmp_path / "r")]) == 2
    assert expected in capsys.readouterr().err and not (tmp_path / "r").exists()


@pytest.mark.parametrize("law", ["ocl-pd-beta", "norm-optimal", "gradient"])
def test_the_model_identified_about_a_held_load_predicts_the_runs(fmus, tmp_path, law):
    """The load turns the arm with no driven input: the model carries that free motion, and its pulse
    responses are the increments over it (a pulse response taken from the loaded arm as it is would hold the
    drift)."""
    from pyilc.analysis.analyze import analyze
    data = {"trials": 6, "plant": {"fmu": str(fmus[2]), "step_size": 2e-3, "stop_time": 2.0,
                                   "fixed_inputs": {"tau_dist": LOAD}}, "law": {"name": law, "lead_samples": 150}}
    config = from_dict(data)
    run = IlcRun(config, tmp_path / "run").run(progress=False)
    analysis = analyze(config, trials=6)
    measured = [m.rms_error for m in run.metrics]
    np.testing.assert_allclose(analysis.predicted.rms_error, measured, rtol=1e-6)
    assert any("moves" in note for note in analysis.notes)
    if law != "ocl-pd-beta":
        assert run.law_details.get("linearisation", {}).get("moves_without_input") is not False
    assert measured[-1] < measured[0] / (3 if law != "gradient" else 2)
