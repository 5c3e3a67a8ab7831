"""The analysis on plants with known answers, and its predictions against
actual runs on the FMU."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from pyilc.analysis import analyze as an
from pyilc.experiment import config as cfgmod
from pyilc.experiment.config import RunConfig
from pyilc.errors import DivergenceError
from pyilc.laws.registry import LAW_NAMES
from pyilc.laws import NormOptimalLaw, PDGains, make_pd_law
from pyilc.plant import FmuPlant
from pyilc.experiment.setup import build_law, plant_options, reference_trajectory
from pyilc.run.runner import IlcRun

H = 0.01
N = 200


def first_order(a: float = 0.5, b: float = 0.5) -> an.LiftedPlant:
    """y[k+1] = a y[k] + b u[k]: g[k] = b a^(k-1)."""
    g = np.r_[0.0, b * a ** np.arange(N)]
    return an.LiftedPlant(H, {"tip_angle": g, "hub_angle": g})


def double_integrator() -> an.LiftedPlant:
    """y'' = u with a zero-order hold: g[k] = h^2 (k - 1/2)."""
    g = np.r_[0.0, H ** 2 * (np.arange(1, N + 1) - 0.5)]
    return an.LiftedPlant(H, {"tip_angle": g, "hub_angle": g})


def lifted_run(lifted: an.LiftedPlant) -> an.LiftedRun:
    t = np.arange(lifted.n) * H
    return an.LiftedRun(lifted, np.sin(t), "tip_angle", ("tip_angle", "hub_angle"))


@pytest.mark.parametrize("psi", [0.4, 1.0, 1.8, 2.5, 5.0])
def test_p_type_on_a_first_order_plant_has_spectral_radius_1_minus_psi_b(psi):
    run = lifted_run(first_order())
    law = make_pd_law("p", PDGains(psi2=psi), H, lead_samples=1)
    assert an.spectral_radius(run.trial_map(law)) == pytest.approx(abs(1 - 0.5 * psi), rel=1e-6)


def test_first_order_monotone_gain_does_not_rise_and_divergent_gain_diverges():
    run = lifted_run(first_order())
    monotone = make_pd_law("p", PDGains(psi2=0.5), H, lead_samples=1)
    assert an.two_norm(run.trial_map(monotone)) < 1
    rms = run.run(monotone, 15).rms_error
    assert np.all(np.diff(rms) <= 0) and rms[-1] < 1e-3 * rms[0]
    divergent = make_pd_law("p", PDGains(psi2=5.0), H, lead_samples=1)
    assert an.spectral_radius(run.trial_map(divergent)) > 1
    assert run.run(divergent, 40).rms_error[-1] > 10 * run.run(divergent, 1).rms_error[0]


def test_double_integrator_converges_asymptotically_but_not_monotonically():
    run = lifted_run(double_integrator())
    law = make_pd_law("p", PDGains(psi2=100.0), H, lead_samples=1)
    T = run.trial_map(law)
    assert an.spectral_radius(T) == pytest.approx(abs(1 - 100.0 * H ** 2 / 2), rel=1e-6)
    assert an.two_norm(T) > 10  # huge transient growth before the asymptotic decay
    rms = run.run(law, 6).rms_error
    assert rms.max() > 10 * rms[0]


def test_markov_parameter_of_the_double_integrator_is_one():
    assert double_integrator().markov_parameter("tip_angle") == pytest.approx(1.0)


def test_norm_optimal_error_map_is_a_contraction():
    law = NormOptimalLaw(double_integrator().pulse("tip_angle"), H, weight=1e-6, solver="dense")
    norm, exact = law.error_map_two_norm(explicit_limit=2500, power_iterations=30)
    assert exact
    E = np.eye(N) - law.G @ np.linalg.solve(law.G.T @ law.G + law.weight * np.eye(N), law.G.T)
    assert norm == pytest.approx(np.linalg.norm(E, 2), rel=1e-6)
    assert 0 < norm < 1


@pytest.mark.parametrize("weight", [1e-6, 1e-2])
def test_beyond_the_explicit_limit_the_error_map_norm_is_a_close_lower_bound(weight):
    """The power-iteration estimate against the exact eigenvalue on plants where both run (the limit lowered)."""
    for lifted in (first_order(), double_integrator()):
        law = NormOptimalLaw(lifted.pulse("tip_angle"), H, weight=weight, solver="dense")
        exact, _ = law.error_map_two_norm(explicit_limit=2500, power_iterations=30)
        estimate, is_exact = law.error_map_two_norm(explicit_limit=10, power_iterations=30)
        assert not is_exact and 0.99 * exact <= estimate <= exact * (1 + 1e-12)


def short(fmu, **law) -> RunConfig:
    c = RunConfig()
    c.plant.fmu = str(fmu)
    c.plant.stop_time, c.plant.step_size = 1.0, 2e-3
    c.trials = 8
    kept = {f.name: getattr(c.law, f.name) for f in dataclasses.fields(c.law) if f.name not in ("name", "options")}
    c.law = cfgmod.LawConfig(name=law.pop("name", c.law.name), **kept)  # the default law's keys, the law's own options
    for k, v in law.items():
        setattr(c.law, k, v)
    return cfgmod.validate(c)


@pytest.mark.parametrize("law", [dict(name="ocl-pd"), dict(name="pd"), dict(name="norm-optimal"),
                                 dict(name="ocl-pd", feedback_outputs=["hub_angle"], psi1=10.0, phi1=2.0),
                                 dict(name="ocl-pd-beta")],
                         ids=["ocl-pd", "pd", "norm-optimal", "ocl-pd-hub", "ocl-pd-beta"])
def test_prediction_matches_an_actual_run_on_the_fmu(fmus, tmp_path, law):
    config = short(fmus[2], **law)
    with FmuPlant(fmus[2], plant_options(config), config.law.feedback_outputs) as plant:
        lifted = an.identify(plant)
        learning = build_law(config, plant)
        recorded = plant.recorded
    predicted = an.LiftedRun(lifted, reference_trajectory(config), "tip_angle", recorded).run(learning, config.trials)
    actual = IlcRun(config, tmp_path / "run").run(progress=False).metrics
    np.testing.assert_allclose([m.rms_error for m in actual], predicted.rms_error, rtol=1e-6)
    np.testing.assert_allclose([m.max_abs_error for m in actual], predicted.max_abs_error, rtol=1e-6)


def test_identification_is_cached_per_fmu_and_parameters(fmus, tmp_path):
    options = plant_options(short(fmus[2]))
    with FmuPlant(fmus[2], options) as plant:
        first = an.identify(plant, tmp_path)
        again = an.identify(plant, tmp_path)
    assert len(list(tmp_path.glob("lifted_*.npz"))) == 1
    np.testing.assert_array_equal(first.responses["tip_angle"], again.responses["tip_angle"])
    options.parameters = {"m_tip": 0.3}
    with FmuPlant(fmus[2], options) as plant:
        heavy = an.identify(plant, tmp_path)
    assert len(list(tmp_path.glob("lifted_*.npz"))) == 2
    assert not np.allclose(heavy.responses["tip_angle"], first.responses["tip_angle"])


def test_a_divergent_verdict_diverges_and_a_monotone_one_does_not_rise(fmus, tmp_path):
    divergent = short(fmus[2], name="pd", psi2=500.0, phi2=0.0, q_cutoff_hz=0.0)
    divergent.divergence_bound = 10.0
    report = an.analyze(divergent)
    assert report.trial_maps[0].spectral_radius > 1 and not report.trial_maps[0].converges
    with pytest.raises(DivergenceError):
        IlcRun(divergent, tmp_path / "d").run(progress=False)
    monotone = short(fmus[2], name="norm-optimal")
    report = an.analyze(monotone)
    assert report.monotone_in_error
    assert an.Analysis.from_dict(report.to_dict()).to_dict() == report.to_dict()  # what a cache keeps
    rms = [m.rms_error for m in IlcRun(monotone, tmp_path / "m").run(progress=False).metrics]
    assert all(b <= a for a, b in zip(rms, rms[1:]))


def test_cli_analyze_writes_json_and_plot(fmus, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(cfgmod.to_toml(short(fmus[2])))
    proc = subprocess.run([sys.executable, "-m", "pyilc", "analyze", "--config", str(cfg), "--out", str(tmp_path / "a"),
                           "--factors", "1,2"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "a" / "analysis.json").read_text())
    assert [m["factor"] for m in result["trial_map"]] == [1.0, 2.0]
    for m in result["trial_map"]:
        assert {"rho1", "rho2", "spectral_radius", "two_norm", "frequency_check"} <= set(m)
    assert len(result["predicted_rms"]) == 8 and result["norm_optimal_floor"]["rms"] > 0
    assert (tmp_path / "a" / "analysis.png").stat().st_size > 10_000


def test_tune_picks_the_best_monotone_point_and_writes_a_runnable_config(fmus, tmp_path):
    from pyilc.run.tune import tune, write_results
    config = short(fmus[2], name="d", lead_samples=20)
    grid = {("psi1", "phi1"): [(0.0, 0.0)], "psi2": [0.0], "phi2": [0.05, 0.1, 50.0], "lead_samples": [20],
            "q_cutoff_hz": [2.0]}
    candidates = tune(config, [{"m_tip": 0.1}, {"m_tip": 0.3}], grid, trials=6)
    assert len(candidates) == 3
    best = candidates[0]
    feasible = [c for c in candidates if c.monotone]
    assert best.monotone and best.worst_final_rms == min(c.worst_final_rms for c in feasible)
    assert best.values["phi2"] == 0.1  # learns fastest without a rise; 50 diverges
    assert not candidates[-1].monotone and candidates[-1].values["phi2"] == 50.0
    path = write_results(candidates, config, tmp_path)
    tuned = cfgmod.load(path)
    assert tuned.law.phi2 == best.values["phi2"]
    rows = (tmp_path / "tune.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("psi1,")
    result = IlcRun(tuned, tmp_path / "run").run(progress=False)  # the config runs as written
    assert len(result.metrics) == config.trials


def test_frequency_check_matches_the_symbol_of_p_type_learning_on_a_first_order_plant():
    a, b, psi = 0.5, 0.5, 1.2
    run = lifted_run(first_order(a, b))
    T = run.trial_map(make_pd_law("p", PDGains(psi2=psi), H, lead_samples=1))
    f = np.array([2.0, 5.0, 10.0, 20.0])  # Hz, with h = 0.01 s
    symbol = np.abs(1 - psi * b / (1 - a * np.exp(-2j * np.pi * f * H)))
    np.testing.assert_allclose(an.frequency_gains(T, H, f), symbol, rtol=1e-6)
    check = an.frequency_check(T, H)
    assert check.fails_at_hz == [x for x, g in zip(check.frequencies_hz, check.gain) if g >= 1]


@pytest.mark.parametrize("delay", [1, 2])
def test_prediction_matches_a_run_with_a_delayed_feedback(fmus, tmp_path, delay):
    config = short(fmus[2], name="ocl-pd", feedback_delay_samples=delay)
    report = an.analyze(config, factors=(1.0,))
    actual = IlcRun(config, tmp_path / "run").run(progress=False).metrics
    np.testing.assert_allclose([m.rms_error for m in actual], report.predicted.rms_error, rtol=1e-6)
    undelayed = an.analyze(short(fmus[2], name="ocl-pd"), factors=(1.0,))
    assert abs(report.predicted.rms_error[-1] - undelayed.predicted.rms_error[-1]) > 1e-6  # the delay changes the run
    with pytest.raises(cfgmod.ConfigError, match=r"law.feedback_delay_samples = -1 must be in \[0, 500\)"):
        short(fmus[2], feedback_delay_samples=-1)


@pytest.mark.parametrize("step", [5e-3, 1e-3])
@pytest.mark.parametrize("law", LAW_NAMES)
def test_every_law_is_predicted_exactly_at_each_step_size(fmus, tmp_path, law, step):
    """Each law with its own defaults (the lead kept at 0.45 s, the default's), 1 s trials."""
    data = {"trials": 6, "plant": {"fmu": str(fmus[2]), "stop_time": 1.0, "step_size": step},
            "law": {"lead_samples": round(0.45 / step)}}
    config = cfgmod.for_law(data, law)
    report = an.analyze(config, factors=(1.0,))
    actual = IlcRun(config, tmp_path / "run").run(progress=False).metrics
    np.testing.assert_allclose([m.rms_error for m in actual], report.predicted.rms_error, rtol=1e-6)
    np.testing.assert_allclose([m.max_abs_error for m in actual], report.predicted.max_abs_error, rtol=1e-6)


@pytest.mark.slow
def test_a_long_horizon_analysis_predicts_its_run(fmus, tmp_path):
    """0.1 ms over 6 s, 60,001 samples: matrix-free trial maps, the Riccati floor; the prediction equals the run."""
    from pyilc.analysis.sensitivity import at_step_size
    base = RunConfig()
    base.plant.fmu, base.trials = str(fmus[2]), 5
    config = at_step_size(cfgmod.validate(base), 1e-4)
    report = an.analyze(config, factors=(1.0,))
    assert report.samples == 60_001 and report.trial_maps[0].two_norm > 1
    actual = IlcRun(config, tmp_path / "run").run(progress=False).metrics
    np.testing.assert_allclose([m.rms_error for m in actual], report.predicted.rms_error, rtol=1e-6)
    assert report.norm_optimal_floor.rms_error < 5e-3


def test_norm_optimal_at_the_default_horizon_is_analysed_without_its_gram_matrix(fmus, tmp_path):
    config = cfgmod.for_law({"trials": 5, "plant": {"fmu": str(fmus[2])}}, "norm-optimal")  # 6,001 samples
    report = an.analyze(config)
    assert "estimated by 30 power iterations" in " ".join(report.notes)
    assert 0.99 < report.error_map_two_norm <= 1.0 and report.monotone_in_error
    actual = IlcRun(config, tmp_path / "run").run(progress=False).metrics
    np.testing.assert_allclose([m.rms_error for m in actual], report.predicted.rms_error, rtol=1e-6)
