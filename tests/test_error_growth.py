"""A law whose error cannot grow on its model (norm-optimal, gradient,
gradient-cg:
``LawEntry.monotone``) says so when a run grows it: on the arm with hub
friction over 1 s the pulse model passes its superposition check, and
norm-optimal ILC throws the tip from 0.54 to 4.5 rad in one update. The
note names the trials and the way out; a linear plant, a Q filter, noise,
and a PD-family law get none."""

from __future__ import annotations

import pytest

from pyilc.experiment.config import from_dict
from pyilc.run.history import TrialMetrics
from pyilc.run.runner import IlcRun, error_growth_note

FRICTION = {"hub_coulomb": 0.05, "b_hub": 0.01}


def metrics(*rms: float) -> list[TrialMetrics]:
    return [TrialMetrics(i, 2 * r, r, r, 2 * r, 0.0, 1.0, 0.0, {}) for i, r in enumerate(rms)]


def config(**top):
    law = top.pop("law", {"name": "norm-optimal"})
    return from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": law, **top})


def test_the_first_growth_past_ten_percent_is_named_with_its_trials_and_unit():
    note = error_growth_note(config(), metrics(0.5, 0.3, 0.32, 0.9, 5.0), "rad")
    assert note.startswith("the RMS error grew from 0.32 rad (trial 2) to 0.9 rad (trial 3), which norm-optimal "
                           "cannot do on the linear plant its model describes")  # 0.3 -> 0.32 is within 10 %
    assert note.endswith('law.options.linearisation = "trajectory" with law.options.model_update = "every-trial" '
                         "linearises it along each trial")


@pytest.mark.parametrize("case", ["falls", "round-off at the floor", "p-type", "q filter", "noise", "disturbance"])
def test_no_note_where_the_error_may_grow_or_did_not(case):
    rms = {"falls": (0.5, 0.1, 0.1), "round-off at the floor": (0.5, 1e-12, 3e-12)}.get(case, (0.5, 0.9))
    top = {"p-type": {"law": {"name": "p", "lead_samples": 50}}, "q filter": {"law": {"name": "norm-optimal", "q_cutoff_hz": 5.0}},
           "noise": {"noise_std": 1e-3}, "disturbance": {"disturbance_amplitude": 0.1}}.get(case, {})
    assert error_growth_note(config(**top), metrics(*rms), "rad") is None


def test_the_pulse_model_on_the_friction_arm_grows_the_error_and_the_run_says_why(fmus, tmp_path):
    data = {"trials": 3, "plant": {"fmu": str(fmus[2]), "stop_time": 1.0, "parameters": FRICTION},
            "law": {"name": "norm-optimal"}}
    result = IlcRun(from_dict(data), tmp_path / "friction").run(progress=False, plots=False)
    assert [round(x, 2) for x in result.history.rms_error[:2]] == [0.54, 4.49]
    assert any(n.startswith("the RMS error grew from 0.5416 rad (trial 0) to 4.494 rad (trial 1)")
               for n in result.notes), result.notes
    data["plant"].pop("parameters")
    result = IlcRun(from_dict(data), tmp_path / "linear").run(progress=False, plots=False)
    assert not any("grew" in n for n in result.notes) and result.history.rms_error[-1] < 0.01


def test_conjugate_gradients_grown_by_a_limit_are_named_with_a_way_out_that_runs():
    """gradient-cg on the arm with |tau| <= 0.5 N m (2 ms, 3 s) went from 0.707 to 3.84 rad in one trial without a
    word; it has no trajectory model, so the advice names the laws that have one."""
    note = error_growth_note(config(law={"name": "gradient-cg"}), metrics(0.707, 3.84), "rad")
    assert note.startswith("the RMS error grew from 0.707 rad (trial 0) to 3.84 rad (trial 1), which gradient-cg")
    assert note.endswith('norm-optimal and gradient ILC with law.options.linearisation = "trajectory" and '
                         'law.options.model_update = "every-trial" linearise it along each trial')
    law = {"name": "gradient", "linearisation": "trajectory", "model_update": "every-trial"}
    assert from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": law}).law.name == "gradient"  # accepted
