"""``law.initial_input_file``: the first trial's feed-forward from a CSV
(issue 23, item 3). A run started from its own ``u_final.csv`` begins where
it ended, exactly; the model-based laws identify the plant about that
input; the file is part of the run's identity; a bad file is refused by
name before anything is written."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pyilc.experiment.config import ConfigError, from_dict
from pyilc.errors import RunFolderError
from pyilc.run.runner import IlcRun


def arm_data(fmu, trials: int, **law) -> dict:
    return {"trials": trials, "plant": {"fmu": str(fmu), "step_size": 2e-3, "stop_time": 2.0},
            "law": {"lead_samples": 150, **law}}


@pytest.mark.parametrize("law", ["pd", "norm-optimal"])
def test_a_run_started_from_its_own_u_final_begins_where_it_ended(fmus, tmp_path, law):
    first = IlcRun(from_dict(arm_data(fmus[2], 4, name=law)), tmp_path / "first").run(progress=False)
    again = IlcRun(from_dict(arm_data(fmus[2], 2, name=law, initial_input_file=str(tmp_path / "first" / "u_final.csv"))),
                   tmp_path / "again").run(progress=False)
    assert again.metrics[0].rms_error == first.metrics[-1].rms_error  # the same bits: the same input
    ended = np.load(tmp_path / "first" / "trials" / "trial_0003.npz")
    began = np.load(tmp_path / "again" / "trials" / "trial_0000.npz")
    np.testing.assert_array_equal(began["u"], ended["u"])
    assert again.metrics[1].rms_error < again.metrics[0].rms_error  # and it goes on learning


def test_the_model_is_identified_about_the_initial_input(fmus, tmp_path):
    """On the (linear) arm, the tangent at any input is the plant: the analysis from a warm start predicts the run
    to 1e-6, its free-motion term cancelling what the initial input's own response adds."""
    from pyilc.analysis.analyze import analyze
    IlcRun(from_dict(arm_data(fmus[2], 3, name="pd")), tmp_path / "first").run(progress=False)
    config = from_dict(arm_data(fmus[2], 4, name="norm-optimal",
                                initial_input_file=str(tmp_path / "first" / "u_final.csv")))
    run = IlcRun(config, tmp_path / "warm").run(progress=False)
    np.testing.assert_allclose(analyze(config, trials=4).predicted.rms_error, [m.rms_error for m in run.metrics],
                               rtol=1e-6)


def test_a_resume_with_another_initial_input_is_refused(fmus, tmp_path):
    start = tmp_path / "u0.csv"
    t = np.arange(1001) * 2e-3
    start.write_text("time,tau\n" + "".join(f"{float(a)!r},{0.01 * math.sin(a)!r}\n" for a in t))
    data = arm_data(fmus[2], 2, name="pd", initial_input_file=str(start))
    IlcRun(from_dict(data), tmp_path / "run").run(progress=False)
    start.write_text("time,tau\n" + "".join(f"{float(a)!r},{0.02 * math.sin(a)!r}\n" for a in t))
    with pytest.raises(RunFolderError, match=f"law.initial_input_file {start} has other contents"):
        IlcRun(from_dict({**data, "trials": 3}), tmp_path / "run").run(progress=False)


@pytest.mark.parametrize("text,expected", [
    ("time,force\n0,0\n2,0\n", "law.initial_input_file {path} has no column tau"),
    ("time,tau\n0,0\n1,0\n", "law.initial_input_file {path} covers [0, 1] s, not the horizon [0, 2] s"),
    ("time,tau\n0,0\n2,nan\n", "law.initial_input_file {path}, line 3"),
])
def test_a_bad_initial_input_file_is_refused_by_name(fmus, tmp_path, text, expected):
    path = tmp_path / "u0.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as refused:
        from_dict(arm_data(fmus[2], 2, initial_input_file=str(path)))
    assert expected.format(path=path) in str(refused.value)
