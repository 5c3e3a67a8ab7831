"""Laws as a registry: a law defined here, in the test, and registered with
one ``LawEntry`` runs, resumes, tunes, is analysed and exports through every
command, without any other module knowing its name."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pyilc.cli import main
from pyilc.experiment.config import ConfigError, from_dict, load
from pyilc.laws import LearningLaw
from pyilc.laws.registry import (LAW_NAMES, AnalysisSetting, FrozenLaw, LawAnalysis, LawEntry, law_entry, law_names,
                                 register, unregister)
from pyilc.run.runner import IlcRun

NAME = "toy-lead-p"


class LeadP(LearningLaw):
    """u_{i+1}[k] = u_i[k] + gain e_i[k + lead] (zero past the horizon): P-type learning with a lead."""

    name = NAME

    def __init__(self, step_size: float, gain: float, lead: int):
        super().__init__(step_size)
        self.gain, self.lead = gain, lead

    def learning_update(self, history):
        last = history[-1]
        ahead = np.zeros_like(last.e)
        ahead[: len(last.e) - self.lead] = last.e[self.lead:]
        return last.u + self.gain * ahead

    def feedforward_transpose(self, w):
        """(F_u^T w, F_e^T w) of F(u, e) = u + gain lead(e): the lead's transpose is a lag."""
        on_e = np.zeros_like(w)
        on_e[self.lead:] = self.gain * w[: len(w) - self.lead]
        return w.copy(), on_e


def analyse_lead_p(law: LeadP, setting: AnalysisSetting) -> LawAnalysis:
    """Its trial map (the law is a fixed map already) and a line of its own."""
    return LawAnalysis([FrozenLaw(1.0, law)], notes=[f"toy law with a lead of {law.lead} samples"])


def build_lead_p(setup) -> LeadP:
    options = setup.config.law.options
    return LeadP(setup.step_size, options["gain"], options["lead"])


@pytest.fixture(scope="module", autouse=True)
def toy_law():
    entry = register(LawEntry(NAME, "P-type learning with a lead (a test's own law)", build_lead_p,
                              options={"gain": 0.05, "lead": 200}, tune_grid={"gain": [0.02, 0.05]},
                              analyse=analyse_lead_p))
    yield entry
    unregister(NAME)


def toy_data(fmu, trials: int = 5, **options) -> dict:
    return {"trials": trials, "plant": {"fmu": str(fmu), "step_size": 2e-3, "stop_time": 2.0},
            "law": {"name": NAME, **({"options": options} if options else {})}}


def expected_rms(fmu, trials: int, gain: float = 0.05, lead: int = 200) -> list[float]:
    """The law's errors computed here without the registry: the plant stepped by hand through FmuPlant."""
    from pyilc.experiment.config import RunConfig
    from pyilc.laws import TrialData
    from pyilc.plant import FmuPlant, PlantOptions
    options = PlantOptions(step_size=2e-3, stop_time=2.0, inputs=("tau",), tracked=("tip_angle",), record=())
    t = options.time_grid()
    reference = np.sin(2 * np.pi * t / RunConfig().reference.period)[:, None]
    law, history, rms = LeadP(2e-3, gain, lead), [], []
    with FmuPlant(fmu, options) as plant:
        for _ in range(trials):
            trial = plant.run_trial(law.feedforward(history, len(t), 1))
            e = reference - trial.outputs
            history.append(TrialData(trial.u, trial.outputs, e))
            rms.append(float(np.sqrt(np.mean(e ** 2))))
    return rms


def test_a_registered_law_is_offered_by_every_command_and_the_built_ins_stay_first():
    assert law_names()[: len(LAW_NAMES)] == LAW_NAMES and NAME in law_names()
    assert law_entry(NAME).options == {"gain": 0.05, "lead": 200}
    with pytest.raises(ValueError, match="registered already"):
        register(LawEntry(NAME, "again", build_lead_p))


def test_it_runs_and_resumes_as_its_own_code_says(fmus, tmp_path):
    out = tmp_path / "run"
    result = IlcRun(from_dict(toy_data(fmus[2], 3)), out).run(progress=False)
    assert "[law]" in (out / "config.toml").read_text() and load(out / "config.toml").law.options["lead"] == 200
    resumed = IlcRun(from_dict(toy_data(fmus[2], 5)), out).run(progress=False)
    rms = [m.rms_error for m in resumed.metrics]
    np.testing.assert_allclose(rms, expected_rms(fmus[2], 5), rtol=1e-12)
    assert rms[:3] == [m.rms_error for m in result.metrics] and all(b < a for a, b in zip(rms, rms[1:]))


def test_its_options_are_checked_and_another_value_changes_the_run(fmus, tmp_path):
    with pytest.raises(ConfigError, match="unknown key law.options.gian; law 'toy-lead-p' has options: gain, lead"):
        from_dict(toy_data(fmus[2], gian=0.1))
    with pytest.raises(ConfigError, match="law.options.lead = 2.5 must be an integer"):
        from_dict(toy_data(fmus[2], lead=2.5))
    with pytest.raises(ConfigError, match="unknown key law.options.gain; law 'ocl-pd-beta' has options: angle"):
        from_dict({"law": {"options": {"gain": 0.1}}})
    other = IlcRun(from_dict(toy_data(fmus[2], 3, gain=0.02)), tmp_path / "other").run(progress=False)
    np.testing.assert_allclose([m.rms_error for m in other.metrics], expected_rms(fmus[2], 3, gain=0.02), rtol=1e-12)


def test_the_command_line_runs_it_by_name(fmus, tmp_path):
    config = tmp_path / "toy.toml"
    config.write_text("[plant]\nstep_size = 0.002\nstop_time = 2.0\n[law.options]\ngain = 0.02\n")
    assert main(["run", "--config", str(config), "--fmu", str(fmus[2]), "--law", NAME, "--trials", "2", "--quiet",
                 "--out", str(tmp_path / "cli")]) == 0
    rows = (tmp_path / "cli" / "history.csv").read_text().splitlines()[1:]
    np.testing.assert_allclose([float(r.split(",")[2]) for r in rows], expected_rms(fmus[2], 2, gain=0.02),
                               rtol=1e-12)


def test_it_tunes_over_its_own_grid(fmus, tmp_path):
    from pyilc.run.tune import tune, write_results
    config = from_dict(toy_data(fmus[2], 4))
    candidates = tune(config, [{"m_tip": 0.1}, {"m_tip": 0.3}], trials=4)
    assert sorted(c.values["gain"] for c in candidates) == [0.02, 0.05]
    assert candidates[0].values["gain"] == 0.05  # learns faster, and neither rises in 4 trials
    path = write_results(candidates, config, tmp_path)
    assert load(path).law.options == {"gain": 0.05, "lead": 200}
    assert (tmp_path / "tune.csv").read_text().splitlines()[0] == "gain,worst_final_rms,monotone,reduction"


def test_it_is_analysed_by_its_own_code_on_the_lifted_model(fmus):
    from pyilc.analysis.analyze import analyze
    analysis = analyze(from_dict(toy_data(fmus[2], 4)), trials=4)
    np.testing.assert_allclose(analysis.predicted.rms_error, expected_rms(fmus[2], 4), rtol=1e-6)
    assert "toy law with a lead of 200 samples" in analysis.notes


def test_its_analysis_hook_gives_the_trial_map_of_its_own_update(fmus):
    """The hook's frozen law is measured as a matrix built here: on u[0..N-1], T = R (I - gain S G) E with G
    the pulse response's Toeplitz matrix, S the lead by 200 samples, E the extension of u by a copy of its
    last sample (the plant records it so) and R the drop of the last sample."""
    from scipy.linalg import toeplitz
    from pyilc.analysis.analyze import analyze
    from pyilc.model.lifted import identify
    from pyilc.plant import FmuPlant, PlantOptions
    analysis = analyze(from_dict(toy_data(fmus[2], 2)), trials=2)
    [frozen] = analysis.trial_maps
    options = PlantOptions(step_size=2e-3, stop_time=2.0, inputs=("tau",), tracked=("tip_angle",), record=())
    with FmuPlant(fmus[2], options) as plant:
        g = identify(plant).pulse("tip_angle")
    n = len(g)
    G = toeplitz(g, np.zeros(n))
    S = np.eye(n, k=200)
    E = np.vstack([np.eye(n - 1), np.eye(n - 1)[-1:]])
    T = ((np.eye(n) - 0.05 * S @ G) @ E)[:-1]
    assert frozen.factor == 1.0 and frozen.rho1 is None
    assert frozen.two_norm == pytest.approx(np.linalg.norm(T, 2), rel=1e-6)
    assert frozen.spectral_radius == pytest.approx(np.abs(np.linalg.eigvals(T)).max(), rel=1e-6)
    assert frozen.converges == (frozen.spectral_radius < 1)


def test_it_exports_its_feed_forward(fmus, tmp_path):
    from pyilc.export.run_export import export_run
    out = tmp_path / "run"
    IlcRun(from_dict(toy_data(fmus[2], 3)), out).run(progress=False)
    export = export_run(out)
    assert export.connections == [("controller", "tau", "plant", "tau")]  # no feedback: nothing measured
    from test_export import Slave
    last = np.load(out / "trials" / "trial_0002.npz")
    plant, controller = Slave(fmus[3], "plant", step=2e-3), Slave(export.fmus[3], "controller", step=2e-3)
    tip = [plant.get("tip_angle")]
    for k in range(1000):
        plant.set("tau", controller.get("tau"))
        plant.step(k)
        controller.step(k)
        tip.append(plant.get("tip_angle"))
    np.testing.assert_allclose(tip, last["y"][:, 0], rtol=0, atol=1e-9)
    assert json.loads((out / "summary.json").read_text())["config"]["law"]["options"] == {"gain": 0.05, "lead": 200}
