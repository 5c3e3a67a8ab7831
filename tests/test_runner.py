"""Runs on the FMU: outputs on disk, resume after an interrupt, the
divergence stop, configuration errors, the command line."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_csv, simulate_fmu

from pyilc.experiment import config as cfgmod
from pyilc.experiment.config import ConfigError, RunConfig
from pyilc.errors import DivergenceError, PlantError, RunFolderError
from pyilc.plant import FmuPlant
from pyilc.experiment.arm import arm_plant_options
from pyilc.run.runner import IlcRun


def short_config(fmu, **law) -> RunConfig:
    c = RunConfig()
    c.plant.fmu = str(fmu)
    c.plant.stop_time = 1.0
    c.plant.step_size = 2e-3
    c.trials = 4
    kept = {f.name: getattr(c.law, f.name) for f in dataclasses.fields(c.law) if f.name not in ("name", "options")}
    c.law = cfgmod.LawConfig(name=law.pop("name", c.law.name), **kept)  # the default law's keys, the law's own options
    for k, v in law.items():
        setattr(c.law, k, v)
    return cfgmod.validate(c)


def history(out):
    with (out / "history.csv").open() as f:
        return list(csv.DictReader(f))


def test_run_writes_every_product(fmus, tmp_path):
    out = tmp_path / "run"
    result = IlcRun(short_config(fmus[2]), out).run(progress=False)
    rows = history(out)
    assert [int(r["trial"]) for r in rows] == [0, 1, 2, 3]
    assert {"trial", "max_abs_error", "rms_error", "cos_beta", "wall_s"} <= set(rows[0])
    assert all(float(r["wall_s"]) > 0 for r in rows)
    for name in ("u_final.csv", "summary.json", "convergence.png", "tracking.png", "config.toml"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials_finished"] == 4 and summary["config"]["law"]["name"] == "ocl-pd-beta"
    assert summary["final"]["rms_error"] == pytest.approx(result.metrics[-1].rms_error)


def test_without_plots_a_run_writes_everything_but_the_figures(fmus, tmp_path, capsys):
    from pyilc.cli import main
    plotted = IlcRun(short_config(fmus[2]), tmp_path / "plotted").run(progress=False)
    assert main(["run", "--fmu", str(fmus[2]), "--param", "m_tip=0.1", "--trials", "4", "--no-plots", "--quiet",
                 "--out", str(tmp_path / "bare")]) == 0  # the default experiment: its own, longer trials
    bare = IlcRun(short_config(fmus[2]), tmp_path / "bare_api").run(progress=False, plots=False)
    assert [m.rms_error for m in bare.metrics] == [m.rms_error for m in plotted.metrics]
    for out in (tmp_path / "bare", tmp_path / "bare_api"):
        assert not list(out.glob("*.png")) and (out / "summary.json").is_file() and (out / "u_final.csv").is_file()
    assert main(["analyze", "--fmu", str(fmus[2]), "--config", str(tmp_path / "plotted" / "config.toml"),
                 "--trials", "2", "--no-plots", "--quiet", "--out", str(tmp_path / "analysis")]) == 0
    assert not list((tmp_path / "analysis").glob("*.png"))
    assert "analysis.png" not in capsys.readouterr().out


def test_u_final_replays_the_last_trial_in_fmpy_simulate(fmus, tmp_path):
    out = tmp_path / "run"
    IlcRun(short_config(fmus[2]), out).run(progress=False)
    last = np.load(out / "trials" / "trial_0003.npz")
    replay = simulate_fmu(str(fmus[2]), stop_time=1.0, output_interval=2e-3,
                          input=read_csv(str(out / "u_final.csv")), output=["tip_angle"])
    np.testing.assert_allclose(replay["tip_angle"], last["y"][:, 0], rtol=0, atol=1e-9)


def test_resume_after_interrupt_continues_identically(fmus, tmp_path):
    full = tmp_path / "full"
    IlcRun(short_config(fmus[2]), full).run(progress=False)
    part = tmp_path / "part"
    c = short_config(fmus[2])
    c.trials = 2
    IlcRun(c, part).run(progress=False)           # "interrupted" after two trials
    IlcRun(short_config(fmus[2]), part).run(progress=False)
    a, b = history(full), history(part)
    assert len(b) == 4
    for ra, rb in zip(a, b):
        assert ra["rms_error"] == rb["rms_error"] and ra["cos_beta"] == rb["cos_beta"]


def test_resume_refuses_another_configuration(fmus, tmp_path):
    out = tmp_path / "run"
    IlcRun(short_config(fmus[2]), out).run(progress=False)
    with pytest.raises(RunFolderError, match="law.psi1") as refused:  # the folder's state, not a value's
        IlcRun(short_config(fmus[2], psi1=5.0), out).run(progress=False)
    assert not isinstance(refused.value, ConfigError)


def test_divergence_stops_with_a_message_and_keeps_the_trials(fmus, tmp_path):
    out = tmp_path / "run"
    c = short_config(fmus[2], name="pd", psi2=500.0, phi2=0.0, q_cutoff_hz=0.0)
    c.trials = 20
    c.divergence_bound = 5.0
    with pytest.raises(DivergenceError, match="exceeds divergence_bound = 5 rad"):
        IlcRun(c, out).run(progress=False)
    rows = history(out)
    assert 1 <= len(rows) < 20
    assert float(rows[-1]["max_abs_error"]) > 5.0
    assert len(list((out / "trials").glob("trial_*.npz"))) == len(rows)
    assert (out / "summary.json").exists()


@pytest.mark.parametrize("data,key", [
    ({"law": {"name": "fancy"}}, "law.name"),
    ({"law": {"psi1": "big"}}, "law.psi1"),
    ({"law": {"q_cutoff_hz": 900.0}}, "law.q_cutoff_hz"),
    ({"plant": {"step_size": -1.0}}, "plant.step_size"),
    ({"trials": 0}, "trials"),
    ({"trails": 3}, "trails"),
    ({"reference": {"kind": "square"}}, "reference.kind"),
    ({"law": {"lead_samples": 1.5}}, "law.lead_samples"),
    ({"law": {"lead_samples": 7000}}, "law.lead_samples"),
    ({"plant": {"parameters": {"m_tip": "heavy"}}}, "plant.parameters.m_tip"),
])
def test_bad_config_values_name_the_key(data, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        cfgmod.from_dict(data)


def test_config_round_trips_through_toml(tmp_path):
    c = RunConfig()
    c.plant.parameters["m_tip"] = 0.3
    path = tmp_path / "c.toml"
    path.write_text(cfgmod.to_toml(c))
    assert cfgmod.load(path) == c


def test_bad_fmu_parameter_is_a_clear_plant_error(fmus):
    with pytest.raises(PlantError, match="L = -1 is below its minimum"):
        FmuPlant(fmus[2], arm_plant_options(stop_time=0.1, parameters={"L": -1.0}))
    with pytest.raises(PlantError, match="no parameter 'Lx'"):
        FmuPlant(fmus[2], arm_plant_options(stop_time=0.1, parameters={"Lx": 1.0}))


def test_plant_rewinds_by_state_and_by_reset_identically(fmu):
    u = np.sin(np.arange(501) * 1e-3 * 5)
    results = {}
    for method in ("state", "reset"):
        with FmuPlant(fmu, arm_plant_options(stop_time=0.5, rewind=method, parameters={"m_tip": 0.2})) as p:
            assert p.rewind_method == method
            first, second = p.run_trial(u), p.run_trial(u)
            np.testing.assert_array_equal(first.outputs, second.outputs)
            results[method] = second.outputs
    np.testing.assert_array_equal(results["state"], results["reset"])


def test_cli_run_and_compare(fmus, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(cfgmod.to_toml(short_config(fmus[3])))
    run = subprocess.run([sys.executable, "-m", "pyilc", "run", "--config", str(cfg), "--trials", "2",
                          "--out", str(tmp_path / "r"), "--param", "m_tip=0.2", "--quiet"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "RMS error" in run.stdout
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["config"]["plant"]["parameters"] == {"m_tip": 0.2}
    cmp_ = subprocess.run([sys.executable, "-m", "pyilc", "compare", "--config", str(cfg), "--laws", "pd,ocl-pd,norm-optimal",
                           "--trials", "2", "--out", str(tmp_path / "c"), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert cmp_.returncode == 0, cmp_.stderr
    rows = list(csv.DictReader((tmp_path / "c" / "compare.csv").open()))
    assert {r["law"] for r in rows} == {"pd", "ocl-pd", "norm-optimal"} and len(rows) == 6
    assert (tmp_path / "c" / "compare.png").is_file()
    summary = {r["law"]: r for r in csv.DictReader((tmp_path / "c" / "compare_summary.csv").open())}
    assert set(summary) == {"pd", "ocl-pd", "norm-optimal"}
    for law, r in summary.items():
        finals = [float(x["rms_error"]) for x in rows if x["law"] == law]
        assert float(r["rms_final"]) == finals[-1] and int(r["trials"]) == 2
        assert float(r["reduction_vs_zero_input"]) == pytest.approx(float(r["rms_zero_input"]) / finals[-1])
    assert "vs zero" in cmp_.stdout and "settles" in cmp_.stdout
    bad = subprocess.run([sys.executable, "-m", "pyilc", "run", "--param", "m_tip"], capture_output=True, text=True)
    assert bad.returncode != 0 and "NAME=VALUE" in bad.stderr


def test_a_law_whose_gains_are_all_zero_is_refused_by_name(fmus, tmp_path):
    with pytest.raises(ConfigError, match="law 'p' uses psi2, all 0.*law.psi2"):
        IlcRun(short_config(fmus[2], name="p", psi2=0.0), tmp_path / "p").run(progress=False)
    assert not (tmp_path / "p").exists()


def test_default_experiment_meets_the_documented_target(fmus, tmp_path):
    """README: with the shipped gains, the paper's law (the default) takes the
    tip RMS error down at least 10x from trial 1 to trial 30 with no rise
    after trial 3."""
    c = RunConfig()
    c.plant.fmu = str(fmus[2])
    assert c.law.name == "ocl-pd-beta"
    result = IlcRun(cfgmod.validate(c), tmp_path / "default").run(progress=False)
    rms = [m.rms_error for m in result.metrics]
    assert len(rms) == 30
    assert rms[0] / rms[-1] >= 10.0, rms
    assert all(b <= a for a, b in zip(rms[2:], rms[3:])), rms  # from trial 3 to 4 on


def test_disturbance_and_noise_are_seeded_and_vary_per_trial(fmus, tmp_path):
    def run(out, seed):
        c = short_config(fmus[2])
        c.trials = 2
        c.disturbance_amplitude, c.noise_std, c.seed = 0.05, 1e-3, seed
        IlcRun(cfgmod.validate(c), out).run(progress=False)
        return [np.load(out / "trials" / f"trial_{i:04d}.npz") for i in range(2)]

    a, b, other = run(tmp_path / "a", 1), run(tmp_path / "b", 1), run(tmp_path / "c", 2)
    for za, zb in zip(a, b):  # same seed: identical
        np.testing.assert_array_equal(za["y_measured"], zb["y_measured"])
    noise0 = a[0]["y_measured"] - a[0]["y"]
    noise1 = a[1]["y_measured"] - a[1]["y"]
    assert 0.5e-3 < noise0.std() < 2e-3 and not np.allclose(noise0, noise1)
    assert not np.allclose(a[0]["y"], other[0]["y"])  # another seed, another disturbance
    clean = short_config(fmus[2])
    clean.trials = 1
    IlcRun(clean, tmp_path / "clean").run(progress=False)
    assert not np.allclose(np.load(tmp_path / "clean" / "trials" / "trial_0000.npz")["y"], a[0]["y"])


def test_each_law_has_its_own_defaults_and_set_keys_apply_to_every_law():
    for name, defaults in cfgmod.LAW_DEFAULTS.items():
        for h in (0.001, 0.004):  # the lead is a time: its samples at each step size, rounded
            law = cfgmod.from_dict({"plant": {"step_size": h}, "law": {"name": name}}).law
            assert {k: getattr(law, k) for k in defaults if k != "lead_time"} == \
                {k: v for k, v in defaults.items() if k != "lead_time"}, name
            assert law.lead_samples == round(defaults["lead_time"] / h), (name, h)
    assert cfgmod.LAW_DEFAULTS["p"]["lead_time"] == 1.2 and cfgmod.from_dict({"law": {"name": "p"}}).law.lead_samples \
        == 1200 and cfgmod.from_dict({"plant": {"step_size": 0.004}, "law": {"name": "p"}}).law.lead_samples == 300
    assert cfgmod.from_dict({}).law == RunConfig().law  # the default experiment is ocl-pd-beta's
    p = cfgmod.from_dict({"law": {"name": "p", "lead_samples": 300}}).law
    assert (p.psi2, p.lead_samples, p.psi1) == (cfgmod.LAW_DEFAULTS["p"]["psi2"], 300, 0.0)
    data = {"trials": 3, "law": {"phi2": 0.15}}
    assert cfgmod.for_law(data, "ocl-pd").law.phi2 == 0.15  # set by the user: kept
    assert cfgmod.for_law(data, "p").law.psi2 == cfgmod.LAW_DEFAULTS["p"]["psi2"]  # left out: the law's own
    assert cfgmod.for_law(data, "p").trials == 3 and data == {"trials": 3, "law": {"phi2": 0.15}}


def test_a_refused_law_writes_nothing(fmus, tmp_path):
    data = {"plant": {"fmu": str(fmus[2])}, "law": {"name": "cl-pd", "psi1": 0.0, "phi1": 0.0}}
    with pytest.raises(ConfigError, match="law 'cl-pd' uses psi1, phi1, all 0"):
        IlcRun(cfgmod.from_dict(data), tmp_path / "out").run(progress=False)
    assert not (tmp_path / "out").exists()


def test_summary_reports_the_zero_input_baseline_and_the_convergence_speed(fmus, tmp_path):
    out = tmp_path / "run"
    result = IlcRun(short_config(fmus[2]), out).run(progress=False)
    summary = json.loads((out / "summary.json").read_text())
    t = np.arange(501) * 2e-3  # the arm starts at rest: with no input its tip stays at 0, e = y_d
    zero_rms = float(np.sqrt(np.mean(np.sin(np.pi * t / 3) ** 2)))
    assert summary["zero_input"]["rms_error"] == pytest.approx(zero_rms, rel=1e-12)
    assert summary["zero_input"]["max_abs_error"] == pytest.approx(np.sin(np.pi / 3), rel=1e-12)
    final = result.metrics[-1].rms_error
    assert summary["rms_reduction_vs_zero_input"] == pytest.approx(zero_rms / final, rel=1e-12)
    learning = summary["learning"]
    assert learning["rms_zero_input"] == summary["zero_input"]["rms_error"]
    assert learning["reduction_vs_first"] == pytest.approx(result.metrics[0].rms_error / final, rel=1e-12)
    assert 1 <= learning["settling_trial"] <= 4 and learning["rms_at_early_trial"] is None  # fewer trials: undefined
    assert "learning.rms_at_early_trial" in summary["notes"][0]


@pytest.mark.skipif(sys.platform != "linux", reason="the composed name is Linux's; elsewhere it is platform() itself")
def test_the_summary_names_the_platform_as_python_does_without_its_subprocess(monkeypatch):
    """summary.json's versions.platform is platform.platform()'s text, without the `uname -p` it runs."""
    import platform

    from pyilc.run.runner import platform_name
    expected = platform.platform()
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("a subprocess was started"))
    platform._uname_cache = None  # what platform() read is not reused
    assert platform_name() == expected
