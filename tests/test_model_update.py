"""Norm-optimal ILC identified again before every update (``law.model_update
= "every-trial"``, Newton-like ILC), and identification about an input at
the sample where that input is largest when the plant does not respond
linearly at t = 0, on the nonlinear valve (the example plant ``valve-actuator``:
a dead zone of 0.5 A, a 50 ms spool lag and a pilot stage, on 200 bar)."""

from __future__ import annotations

import csv
import math
from types import SimpleNamespace

import numpy as np
import pytest

from pyilc.cli import main
from pyilc.errors import ConfigError, IdentificationError
from pyilc.experiment import model_update
from pyilc.experiment.config import from_dict
from pyilc.model.lifted import SETTLED, _from_start
from pyilc.run.runner import IlcRun

H, STOP = 0.002, 4.0


@pytest.fixture(scope="module")
def half_sine(tmp_path_factory):
    """A warm start of 1.2 sin(pi t / 4 s) A: 0 at t = 0, inside the dead zone, largest (1.2 A) at t = 2 s."""
    path = tmp_path_factory.mktemp("warm") / "half_sine.csv"
    t = np.arange(0.0, STOP + H / 2, H)
    np.savetxt(path, np.column_stack([t, 1.2 * np.sin(np.pi * t / STOP)]), delimiter=",", header="time,i",
               comments="")
    return path


def valve_data(fmu, trials: int = 8, **law) -> dict:
    return {"trials": trials,
            "plant": {"fmu": str(fmu), "inputs": ["i"], "outputs": ["q"], "record": ["x"], "disturbance": "",
                      "step_size": H, "stop_time": STOP, "fixed_inputs": {"p_supply": 2e7}},
            "reference": {"kind": "smooth-sine", "amplitude": 4e-4, "period": STOP},
            "law": {"name": "norm-optimal", **law}}


def history_rows(folder) -> list[dict]:
    with (folder / "history.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def test_the_pulse_moves_to_where_the_warm_start_is_largest_and_gives_the_valves_closed_form(
        foreign_fmus, half_sine, tmp_path):
    """At t = 0 the warm start is 0 A, inside the dead zone, where pulses of 1 and 2 A act as 0.5 and 1.5 A;
    at t = 2 s it is 1.2 A, past it, where the valve is linear: a pulse of a A held over one step opens the
    spool by (1 - d) a (d = exp(-h / tau)) and the pilot by bypass a while it is held, so the flow's response
    is c ((1 - d) + bypass) at the first sample and c (1 - d) d^(k-1) after, c = c_v sqrt(p_supply)."""
    result = IlcRun(from_dict(valve_data(foreign_fmus["valve"], trials=1, initial_input_file=str(half_sine))),
                    tmp_path / "r").run(progress=False)
    assert result.law_details["linearisation"]["pulses_at_s"] == [2.0]
    from pyilc.experiment.setup import Experiment
    with Experiment(from_dict(valve_data(foreign_fmus["valve"], initial_input_file=str(half_sine)))) as e:
        g = e.law.pulse[:, 0, 0]
    c, d, bypass = 1e-7 * math.sqrt(2e7), math.exp(-H / 0.05), 0.2
    k = np.arange(2, 200)
    assert g[0] == 0.0
    assert g[1] == pytest.approx(c * ((1 - d) + bypass), rel=1e-9)
    np.testing.assert_allclose(g[k], c * (1 - d) * d ** (k - 1), rtol=1e-7, atol=1e-12 * c)
    assert np.all(g[1001:] == 0.0)  # past what was left of the trial after t = 2 s


def test_from_rest_the_valve_is_refused_in_one_line_and_nothing_is_written(foreign_fmus, tmp_path, capsys):
    config = tmp_path / "valve.toml"
    config.write_text(f'trials = 3\n[plant]\nfmu = "{foreign_fmus["valve"]}"\ninputs = ["i"]\noutputs = ["q"]\n'
                      'record = ["x"]\ndisturbance = ""\nstep_size = 0.002\nstop_time = 4.0\nfixed_inputs = { p_supply = 2e7 }\n'
                      '[reference]\nkind = "smooth-sine"\namplitude = 4e-4\nperiod = 4.0\n'
                      '[law]\nname = "norm-optimal"\nmodel_update = "every-trial"\n')
    assert main(["run", "--config", str(config), "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "differ by 50% of the response" in err, err
    assert not (tmp_path / "out").exists()


def test_every_trial_learns_the_valve_from_a_warm_start_identifying_about_each_trials_input(
        foreign_fmus, half_sine, tmp_path, monkeypatch):
    abouts = []
    identify = model_update.identify

    def recording(plant, cache_dir, tracked, about):
        abouts.append(np.array(about))
        return identify(plant, cache_dir, tracked, about)

    monkeypatch.setattr(model_update, "identify", recording)
    every = IlcRun(from_dict(valve_data(foreign_fmus["valve"], initial_input_file=str(half_sine),
                                        model_update="every-trial")), tmp_path / "every").run(progress=False)
    rms = [m.rms_error for m in every.metrics]
    assert rms[-1] < rms[0] / 10, rms  # the target: >= 10x (measured 715x in 30 trials, 116x in 8)
    # each update's model is identified about the input the trial before applied: trial files 0..N-2
    assert len(abouts) == 7
    for i, about in enumerate(abouts):
        np.testing.assert_array_equal(about, np.load(tmp_path / "every" / "trials" / f"trial_{i:04d}.npz")["u"])
    # the trial, then at t = 0 the response to the input and two pulses, refused, then two pulses at t = 2 s
    assert [m.experiments for m in every.metrics] == [1] + [6] * 7
    assert every.law_details["model_update"] == "every-trial"
    # past its dead zone the valve's linearisation is the same wherever it is taken: the model identified once
    # about the warm start learns the same, to the round-off of the pulse responses
    once = IlcRun(from_dict(valve_data(foreign_fmus["valve"], initial_input_file=str(half_sine))),
                  tmp_path / "once").run(progress=False)
    assert [m.experiments for m in once.metrics] == [1] * 8
    np.testing.assert_allclose(rms, [m.rms_error for m in once.metrics], rtol=1e-6)


def test_a_resumed_every_trial_run_continues_as_the_uninterrupted_one(foreign_fmus, half_sine, tmp_path):
    data = valve_data(foreign_fmus["valve"], trials=5, initial_input_file=str(half_sine), model_update="every-trial")
    IlcRun(from_dict(data), tmp_path / "whole").run(progress=False)
    IlcRun(from_dict({**data, "trials": 3}), tmp_path / "split").run(progress=False)
    IlcRun(from_dict(data), tmp_path / "split").run(progress=False)
    assert history_rows(tmp_path / "split") == history_rows(tmp_path / "whole")


@pytest.mark.parametrize("law, message", [
    ({"name": "norm-optimal", "model_update": "each"},
     "law.options.model_update = 'each' must be one of once, every-trial"),
    ({"name": "ocl-pd", "model_update": "every-trial"},
     "law.model_update = 'every-trial' is a key of norm-optimal and gradient (law.options.model_update), not of "
     "law.name = 'ocl-pd': leave it out"),
])
def test_a_bad_model_update_is_refused_by_name(law, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        from_dict({"law": law})


def test_the_learner_refuses_every_trial_and_writes_nothing(tmp_path, capsys, fmus):
    config = tmp_path / "c.toml"
    config.write_text(f'[plant]\nfmu = "{fmus[2]}"\nstop_time = 1.0\n[law]\nname = "norm-optimal"\n'
                      'model_update = "every-trial"\n')
    assert main(["learner", "--config", str(config), "--out", str(tmp_path / "L")]) == 2
    assert "cannot run experiments on the plant between simulations" in capsys.readouterr().err
    assert not (tmp_path / "L").exists()


def test_a_response_moved_to_the_start_must_have_died_out():
    options = SimpleNamespace(inputs=("u",), step_size=0.01)
    decaying = np.zeros((11, 1))
    decaying[4:, 0] = 0.5 ** np.arange(7) * [0, 1, 1, 1, 1, 1, 0]  # 0 at the pulse's own sample, 0 at the end
    moved = _from_start(decaying, 4, options, 0)
    assert moved[:, 0].tolist() == [0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0, 0, 0, 0, 0]
    ramp = np.zeros((101, 1))
    ramp[50:, 0] = np.arange(51)  # an integrator: it never settles
    with pytest.raises(IdentificationError, match=r"input u at t = 0.5 s has not died out .* reaches 1 of "):
        _from_start(ramp, 50, options, 0)
    assert SETTLED == 1e-3
