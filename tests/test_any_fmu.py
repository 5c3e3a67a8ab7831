"""pyilc on FMUs that are not ours (built with pythonfmu in the test
session): a SISO mass-spring-damper with a CSV reference and a two-input
two-output plant; every law learns, the targets of the README hold, runs
resume and replay, and every bad name, file or shape is refused before
anything is written."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu

from pyilc.experiment.config import ConfigError, for_law, from_dict
from pyilc.errors import PlantError
from pyilc.laws.registry import LAW_NAMES
from pyilc.run.runner import IlcRun

PD_SET = {"msd": dict(psi1=1.0, phi1=0.5, psi2=2.0, phi2=1.0, lead_samples=20, q_cutoff_hz=2.0),
          "tanks": dict(psi1=2.0, phi1=0.05, psi2=1.0, phi2=0.05, lead_samples=5, q_cutoff_hz=0.0)}
"""One gain set per plant (numbers: the same gain on every channel); each law uses its part of it."""


@pytest.fixture(scope="module")
def reference_csv(tmp_path_factory):
    """x_d(t) = 0.05 (1 - cos(2 pi t / 5 s)) m at 0.1 s stamps: the grid (10 ms) lies between them."""
    path = tmp_path_factory.mktemp("ref") / "x_ref.csv"
    t = np.linspace(0.0, 5.0, 51)
    np.savetxt(path, np.column_stack([t, 0.05 * (1 - np.cos(2 * np.pi * t / 5))]), delimiter=",",
               header="time,x", comments="")
    return path


def msd_data(foreign_fmus, reference_csv, **law) -> dict:
    return {"trials": 15, "reference": {"kind": "csv", "file": str(reference_csv)},
            "plant": {"fmu": str(foreign_fmus["msd"]), "inputs": ["F"], "outputs": ["x"], "record": ["v"],
                      "disturbance": "", "step_size": 0.01, "stop_time": 5.0},
            "law": {**PD_SET["msd"], **law}}


def tanks_data(foreign_fmus, **law) -> dict:
    return {"trials": 15, "reference": {"kind": "smooth-sine", "amplitude": [0.5, 0.3], "period": [4.0, 2.0]},
            "plant": {"fmu": str(foreign_fmus["tanks"]), "inputs": ["q1", "q2"], "outputs": ["h1", "h2"],
                      "record": [], "disturbance": "", "step_size": 0.01, "stop_time": 4.0},
            "law": {**PD_SET["tanks"], **law}}


def rms(result) -> list[float]:
    return [m.rms_error for m in result.metrics]


@pytest.mark.parametrize("law", LAW_NAMES)
def test_every_law_learns_on_the_siso_plant(foreign_fmus, reference_csv, tmp_path, law):
    result = IlcRun(for_law(msd_data(foreign_fmus, reference_csv), law), tmp_path / law).run(progress=False)
    r = rms(result)
    assert len(r) == 15 and r[-1] < 0.3 * r[0], r
    if law == "ocl-pd-beta":  # the README's target: at least 10x in 15 trials (measured 1.5e3x)
        assert r[0] / r[-1] >= 10


@pytest.mark.parametrize("law", LAW_NAMES)
def test_every_law_learns_on_the_two_by_two_plant(foreign_fmus, tmp_path, law):
    result = IlcRun(for_law(tanks_data(foreign_fmus), law), tmp_path / law).run(progress=False)
    r = rms(result)
    assert len(r) == 15 and r[-1] < 0.7 * r[0], r
    if law == "norm-optimal":  # targets: at least 100x in 10 trials
        assert r[0] / r[9] >= 100
    if law == "ocl-pd":  # with scalar (diagonal) gains, at least 5x in 15 trials (measured 304x)
        assert r[0] / r[-1] >= 5


def test_two_by_two_run_files_history_and_replay(foreign_fmus, tmp_path):
    out = tmp_path / "run"
    config = for_law(tanks_data(foreign_fmus, psi2=[[1.0, 0.3], [-0.2, 1.0]]), "ocl-pd")
    result = IlcRun(config, out).run(progress=False)
    with (out / "history.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {"rms_error:h1", "rms_error:h2", "max_abs_error:h1", "max_abs_error:h2"} <= set(rows[0])
    for row in rows:  # the pooled RMS is the root mean square of the two channels' RMS
        h1, h2 = float(row["rms_error:h1"]), float(row["rms_error:h2"])
        assert float(row["rms_error"]) == pytest.approx(np.sqrt((h1 ** 2 + h2 ** 2) / 2), rel=1e-12)
        assert float(row["max_abs_error"]) == max(float(row["max_abs_error:h1"]), float(row["max_abs_error:h2"]))
    assert rms(result)[-1] < 0.05 * rms(result)[0]  # a full (non-diagonal) gain matrix learns too
    header = (out / "u_final.csv").read_text().splitlines()[0]
    assert header == '"time","q1","q2"'
    last = np.load(out / "trials" / "trial_0014.npz")
    replay = simulate_fmu(str(foreign_fmus["tanks"]), stop_time=4.0, output_interval=0.01,
                          input=read_csv(str(out / "u_final.csv")), output=["h1", "h2"])
    np.testing.assert_allclose(replay["h1"], last["y"][:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(replay["h2"], last["y"][:, 1], rtol=0, atol=1e-9)
    assert "h1" in (out / "config.toml").read_text() and "q2" in (out / "config.toml").read_text()


def test_a_resumed_run_on_a_foreign_fmu_continues_identically(foreign_fmus, reference_csv, tmp_path):
    data = msd_data(foreign_fmus, reference_csv)
    whole = IlcRun(for_law(data, "ocl-pd-beta"), tmp_path / "whole").run(progress=False)
    IlcRun(for_law({**data, "trials": 4}, "ocl-pd-beta"), tmp_path / "parts").run(progress=False)
    resumed = IlcRun(for_law(data, "ocl-pd-beta"), tmp_path / "parts").run(progress=False)
    assert rms(resumed) == rms(whole)


def test_the_analysis_predicts_runs_on_foreign_plants(foreign_fmus, reference_csv, tmp_path):
    from pyilc.analysis.analyze import analyze
    siso = for_law({**msd_data(foreign_fmus, reference_csv), "trials": 6}, "ocl-pd")
    report = analyze(siso)
    run = IlcRun(siso, tmp_path / "siso").run(progress=False)
    np.testing.assert_allclose(report.predicted.rms_error, rms(run), rtol=1e-6)
    assert report.trial_maps[0].spectral_radius > 0 and report.notes  # no exact Markov parameter
    mimo = for_law({**tanks_data(foreign_fmus), "trials": 6}, "ocl-pd")
    report = analyze(mimo)
    run = IlcRun(mimo, tmp_path / "mimo").run(progress=False)
    np.testing.assert_allclose(report.predicted.rms_error, rms(run), rtol=1e-6)
    assert not report.trial_maps and "one input and one tracked output" in report.notes[0]
    delayed = for_law({**tanks_data(foreign_fmus, feedback_delay_samples=1), "trials": 4}, "ocl-pd")
    np.testing.assert_allclose(analyze(delayed).predicted.rms_error, rms(IlcRun(delayed, tmp_path / "d").run(progress=False)),
                               rtol=1e-6)


BAD = [
    (dict(plant={"inputs": ["force"]}), PlantError, "has no input 'force'"),
    (dict(plant={"outputs": ["y"]}, reference={"kind": "sine"}), PlantError, "has no output 'y'"),
    (dict(plant={"record": ["a"]}), PlantError, "has no output 'a'"),
    (dict(plant={"parameters": {"k": "stiff"}}), ConfigError, r"plant.parameters.k = 'stiff' must be a finite number"),
    (dict(plant={"parameters": {"spring": 2.0}}), PlantError, "has no parameter 'spring'"),
    (dict(reference={"kind": "csv", "file": "missing.csv"}), ConfigError, "reference.file missing.csv"),
    (dict(law={"psi2": [[1.0, 2.0]]}), ConfigError, r"law.psi2 = \[\[1.0, 2.0\]\] has shape 1-by-2; expected 1-by-1"),
    (dict(law={"feedback_outputs": ["x", "v"]}), ConfigError, "must name one output per tracked output"),
]


@pytest.mark.parametrize("change, error, message", BAD, ids=[m for _, _, m in BAD])
def test_refusals_name_the_value_and_write_nothing(foreign_fmus, reference_csv, tmp_path, change, error, message):
    data = msd_data(foreign_fmus, reference_csv)
    for section, values in change.items():
        data[section] = {**data[section], **values}
    out = tmp_path / "out"
    with pytest.raises(error, match=message):
        IlcRun(for_law(data, "ocl-pd-beta"), out).run(progress=False)
    assert not out.exists()


def test_csv_references_that_miss_an_output_or_the_horizon_are_refused(foreign_fmus, reference_csv, tmp_path):
    short = tmp_path / "short.csv"
    short.write_text("time,x\n0,0\n4.5,0.1\n")
    other = tmp_path / "other.csv"
    other.write_text("time,y\n0,0\n5,0.1\n")
    data = msd_data(foreign_fmus, reference_csv)
    with pytest.raises(ConfigError, match=r"covers \[0, 4.5\] s, not the horizon \[0, 5\] s"):
        from_dict({**data, "reference": {"kind": "csv", "file": str(short)}})
    with pytest.raises(ConfigError, match="has no column x; its header is time,y"):
        from_dict({**data, "reference": {"kind": "csv", "file": str(other)}})


def test_the_command_line_refuses_a_missing_name_in_one_line_and_writes_nothing(foreign_fmus, tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "pyilc", "run", "--fmu", str(foreign_fmus["msd"]), "--inputs", "F",
                          "--outputs", "position", "--out", str(out), "--quiet"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().count("\n") == 0 and "has no output 'position'" in run.stderr
    assert not out.exists()
    ok = subprocess.run([sys.executable, "-m", "pyilc", "run", "--fmu", str(foreign_fmus["msd"]), "--inputs", "F",
                         "--outputs", "x", "--trials", "3", "--out", str(out), "--quiet", "--param", "k=9"],
                        capture_output=True, text=True, timeout=300)
    # the arm's default gains and lead (0.45 s) on this plant: it runs, whatever it learns
    assert ok.returncode == 0, ok.stderr
    assert (out / "u_final.csv").read_text().startswith('"time","F"')


def test_compare_tune_and_sensitivity_run_on_a_foreign_fmu(foreign_fmus, reference_csv, tmp_path):
    import tomllib

    from pyilc.experiment.config import to_toml
    config = tmp_path / "msd.toml"
    config.write_text(to_toml(from_dict({**msd_data(foreign_fmus, reference_csv), "trials": 4})))

    def pyilc(*args):
        return subprocess.run([sys.executable, "-m", "pyilc", *args, "--config", str(config), "--quiet"],
                              capture_output=True, text=True, timeout=600)

    compare = pyilc("compare", "--laws", "pd,ocl-pd-beta,norm-optimal", "--out", str(tmp_path / "c"))
    assert compare.returncode == 0, compare.stderr
    with (tmp_path / "c" / "compare_summary.csv").open() as f:
        assert [r["law"] for r in csv.DictReader(f)] == ["pd", "ocl-pd-beta", "norm-optimal"]
    tune = pyilc("tune", "--law", "ocl-pd", "--grid", "lead_samples=5,20", "--grid", "phi2=0.5,1", "--grid",
                 "psi1=1", "--grid", "phi1=0.5", "--vary", "k=4,6", "--out", str(tmp_path / "t"))
    assert tune.returncode == 0, tune.stderr
    tuned = tomllib.loads((tmp_path / "t" / "tuned.toml").read_text())
    assert tuned["law"]["lead_samples"] in (5, 20) and tuned["plant"]["inputs"] == ["F"]
    with (tmp_path / "t" / "tune.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2 * 2 * 2  # lead x phi2 x q cut-offs of the default grid
    refused = pyilc("tune", "--law", "ocl-pd", "--grid", "lead_samples=5,600", "--out", str(tmp_path / "t2"))
    assert refused.returncode == 2 and "lead_samples = 600 must be below the number of steps 500" in refused.stderr
    assert "set the grid with --grid" in refused.stderr
    sensitivity = pyilc("sensitivity", "--step-sizes", "0.005", "--references", "sine", "--out", str(tmp_path / "s"))
    assert sensitivity.returncode == 0, sensitivity.stderr
    assert "n_modes" not in sensitivity.stderr  # the arm's own parameters are not varied on another FMU
    assert len((tmp_path / "s" / "sensitivity.md").read_text().splitlines()) == 2 + 3  # nominal, h, the sine
    asked = pyilc("sensitivity", "--n-modes", "2,3", "--out", str(tmp_path / "s2"))
    assert asked.returncode == 2 and "--n-modes: FMU " in asked.stderr
    assert "MassSpringDamper.fmu has no parameter n_modes" in asked.stderr
    assert not (tmp_path / "s2").exists()


def test_an_fmi3_array_named_whole_to_the_plant_is_refused_with_its_elements_names(fmus, tmp_path):
    """FmuPlant takes channels: an array variable named whole (the arm's FMI 3 FMU with tip_angle declared as an
    array of 3) is refused with the names of its elements; a run configuration expands it itself
    (tests/test_fmi3_arrays.py)."""
    import zipfile

    from lxml import etree

    from pyilc.plant import FmuPlant
    from pyilc.experiment.arm import arm_plant_options
    array_fmu = tmp_path / "ArrayArm.fmu"
    with zipfile.ZipFile(fmus[3]) as src, zipfile.ZipFile(array_fmu, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                variable = root.find(".//ModelVariables/*[@name='tip_angle']")
                etree.SubElement(variable, "Dimension", start="3")
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            dst.writestr(item, data)
    with pytest.raises(PlantError, match=r"output 'tip_angle' is an array variable \(FMI 3 dimensions \[3\]\): "
                                         r"name its elements, tip_angle\[1\] to tip_angle\[3\]"):
        FmuPlant(array_fmu, arm_plant_options(stop_time=0.1, tracked=("tip_angle",), record=()))
    with FmuPlant(array_fmu, arm_plant_options(stop_time=0.1, tracked=("hub_angle",), record=())) as plant:  # scalars still work
        assert plant.run_trial(np.zeros(101)).outputs.shape == (101, 1)


def test_a_run_parses_its_csv_reference_once_and_a_rewritten_file_again(foreign_fmus, tmp_path, monkeypatch):
    """The configuration's check and the experiment's set-up read one parse of the reference CSV; a file
    rewritten with other contents is parsed anew (its values, not the kept ones, are the reference)."""
    from pyilc import textfiles
    from pyilc.experiment.setup import reference_trajectory
    parses = []
    parse = textfiles._parse_csv
    monkeypatch.setattr(textfiles, "_parse_csv", lambda text: parses.append(text) or parse(text))
    path = tmp_path / "x_ref.csv"
    t = np.linspace(0.0, 5.0, 51)
    np.savetxt(path, np.column_stack([t, 0.05 * np.sin(t)]), delimiter=",", header="time,x", comments="")
    config = from_dict({**msd_data(foreign_fmus, path, name="p"), "trials": 2})
    IlcRun(config, tmp_path / "run").run(progress=False, plots=False)
    assert len(parses) == 1
    np.savetxt(path, np.column_stack([t, 0.07 * np.sin(t)]), delimiter=",", header="time,x", comments="")
    y = reference_trajectory(config)
    assert len(parses) == 2
    np.testing.assert_allclose(y[::10, 0], 0.07 * np.sin(t), rtol=1e-12, atol=1e-15)
