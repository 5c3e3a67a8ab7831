"""The run's history as one typed result (``RunHistory``): its columns, the
CSV it writes and reads back, its figure; and the one PD description
(``LinearPD``) every part of pyilc takes its gains from."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from pyilc import RunHistory, TrialMetrics
from pyilc.experiment import config as cfgmod
from pyilc.experiment.config import RunConfig
from pyilc.experiment.setup import feedback_of
from pyilc.feedback import LinearPD, PDFeedback
from pyilc.run.runner import IlcRun


def short_config(fmu, law: str = "ocl-pd-beta", trials: int = 5) -> RunConfig:
    """A 1 s run of ``law`` with its own default gains."""
    return cfgmod.for_law({"trials": trials, "plant": {"fmu": str(fmu), "stop_time": 1.0, "step_size": 2e-3}}, law)


@pytest.fixture(scope="module")
def finished_run(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("history") / "run"
    return IlcRun(short_config(fmus[2]), out).run(progress=False), out


def test_the_history_columns_are_the_csv_columns(finished_run):
    result, out = finished_run
    with (out / "history.csv").open() as f:
        rows = list(csv.DictReader(f))
    history = result.history
    assert len(history) == 5 and history.outputs == ["tip_angle"] and history.unit == "rad"
    np.testing.assert_array_equal(history.trial, [0, 1, 2, 3, 4])
    for column, key in (("rms_error", "rms_error"), ("max_abs_error", "max_abs_error"),
                        ("rms_error_settled", "rms_error_after_0.5s"), ("cos_beta", "cos_beta"),
                        ("factor", "factor"), ("wall_s", "wall_s")):
        np.testing.assert_array_equal(getattr(history, column), [float(r[key]) for r in rows], err_msg=column)
    rms, peak = history.per_output("tip_angle")
    np.testing.assert_array_equal(rms, [float(r["rms_error:tip_angle"]) for r in rows])
    np.testing.assert_array_equal(peak, [float(r["max_abs_error:tip_angle"]) for r in rows])
    assert history.saturated_fraction is None
    assert result.metrics is history.records and isinstance(history[0], TrialMetrics)
    with pytest.raises(KeyError, match="hub_angle"):
        history.per_output("hub_angle")


def test_to_csv_writes_history_csv_byte_for_byte_and_from_csv_reads_it_back(finished_run, tmp_path):
    result, out = finished_run
    written = result.history.to_csv(tmp_path / "copy.csv")
    assert written.read_bytes() == (out / "history.csv").read_bytes()
    back = RunHistory.from_csv(out / "history.csv", unit="rad")
    assert back == result.history


def test_from_csv_names_a_torn_row(finished_run, tmp_path):
    _, out = finished_run
    lines = (out / "history.csv").read_text().splitlines()
    lines[3] = lines[3][:20]
    (tmp_path / "torn.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="row 4 is not a whole row"):
        RunHistory.from_csv(tmp_path / "torn.csv")


def test_settled_after_s_names_the_settled_columns_and_starts_them(fmus, tmp_path):
    """settled_after_s = 0.25 on a 1 s run: history.csv's settled columns are named after it and hold the RMS and
    max |e| of reference - y over the samples from t = 0.25 s on, computed here from the trial file (not the
    0.5 s ones, which differ); the history reads back with it, the figure and summary say it, and a resume with
    another value is refused."""
    import json

    from pyilc.errors import ConfigError, RunFolderError
    from pyilc.run.rundir import RunFolder
    data = {"trials": 2, "settled_after_s": 0.25, "plant": {"fmu": str(fmus[2]), "stop_time": 1.0, "step_size": 2e-3}}
    result = IlcRun(cfgmod.for_law(data, "ocl-pd-beta"), tmp_path / "run").run(progress=False, plots=False)
    with (tmp_path / "run" / "history.csv").open() as f:
        rows = list(csv.DictReader(f))
    trial = RunFolder(tmp_path / "run").load_trial(1)
    e = (trial["reference"] - trial["y"])[:, 0]
    after = e[trial["time"] >= 0.25]
    assert after.size == 376  # samples 125 .. 500 of 2 ms
    assert float(rows[1]["rms_error_after_0.25s"]) == pytest.approx(np.sqrt(np.mean(after ** 2)), rel=1e-14)
    assert float(rows[1]["max_abs_error_after_0.25s"]) == np.abs(after).max()
    half = e[trial["time"] >= 0.5]
    assert abs(float(rows[1]["rms_error_after_0.25s"]) - np.sqrt(np.mean(half ** 2))) > 1e-3
    back = RunHistory.from_csv(tmp_path / "run" / "history.csv", unit="rad")
    assert back.settled_after_s == 0.25 and back == result.history
    assert "after the first 0.25 s" in back.plot().axes[1].get_title()
    IlcRun(cfgmod.for_law(data, "ocl-pd-beta"), tmp_path / "run").run(progress=False, plots=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["rms_after_0.25s_reduction"] == pytest.approx(
        result.history.rms_error_settled[0] / result.history.rms_error_settled[-1], rel=1e-15)
    with pytest.raises(RunFolderError, match="another configuration"):
        IlcRun(cfgmod.for_law({**data, "settled_after_s": 0.5, "trials": 3}, "ocl-pd-beta"),
               tmp_path / "run").run(progress=False, plots=False)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match=rf"settled_after_s = {bad} must be a finite"):
            cfgmod.for_law({**data, "settled_after_s": bad}, "ocl-pd-beta")


def test_plot_draws_the_convergence_figure_of_the_records(finished_run, tmp_path):
    result, _ = finished_run
    figure = result.history.plot("ocl-pd-beta")
    peak_axes, rms_axes = figure.axes
    x, y = peak_axes.lines[0].get_data()
    np.testing.assert_array_equal(x, [1, 2, 3, 4, 5])  # trials counted from 1 on the axis
    np.testing.assert_array_equal(y, result.history.max_abs_error)
    np.testing.assert_array_equal(rms_axes.lines[0].get_ydata(), result.history.rms_error)
    assert rms_axes.get_ylabel() == "tracking error / rad"
    figure.savefig(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_a_linear_pd_gives_per_step_gains_and_applies_as_its_matrix():
    """kp = factor psi, kd = factor phi / h; ``apply`` is the lifted matrix
    C = D (kp I + kd (I - S)) with S the one-sample shift (no derivative at
    sample 0) and D the delay, written out here entry by entry."""
    h, factor, delay = 0.01, 1.5, 2
    pd = LinearPD(np.zeros(6), 0, 2.0, 0.03, h, factor, delay)
    assert pd.kp[0, 0] == pytest.approx(3.0) and pd.kd[0, 0] == pytest.approx(4.5)
    kp, kd, n = 3.0, 4.5, 6
    C = np.zeros((n, n))
    for k in range(delay, n):
        j = k - delay
        C[k, j] += kp + kd
        if j > 0:
            C[k, j - 1] -= kd
        else:
            C[k, j] -= kd  # no derivative at j = 0: (kp + kd) - kd
    x = np.array([1.0, -2.0, 0.5, 4.0, 3.0, -1.0])
    np.testing.assert_allclose(pd.apply(x), C @ x, rtol=0, atol=1e-12)
    # the Python feedback steps the same law: u_fb[k] from the errors it saw up to k - delay
    feedback = PDFeedback(LinearPD(x, 0, 2.0, 0.03, h, factor, delay))  # reference x, outputs 0: e = x
    feedback.reset()
    stepped = [feedback(k, np.zeros(1))[0] for k in range(n)]
    np.testing.assert_allclose(stepped, C @ x, rtol=0, atol=1e-12)


def test_export_and_the_law_take_one_feedback_description(fmus):
    """The feedback ``pyilc export`` hands to the controller is the one the
    law runs in its trial (the same gains, factor, delay and columns)."""
    config = short_config(fmus[2], "ocl-pd")
    config.law.feedback_delay_samples = 1
    from pyilc.experiment.setup import build_law, open_plant, reference_trajectory
    from pyilc.laws import TrialData
    with open_plant(config) as plant:
        law = build_law(config, plant)
        n = plant.options.n_steps + 1
        y = np.linspace(0, 1, n)[:, None]
        history = [TrialData(np.zeros((n, 1)), y, reference_trajectory(config) - y),
                   TrialData(np.zeros((n, 1)), 2 * y, reference_trajectory(config) - 2 * y)]
        run = law.feedback(history, reference_trajectory(config)).linear_pd()
    exported = feedback_of(config, run.factor)
    for name in ("kp", "kd", "psi", "phi", "reference"):
        np.testing.assert_array_equal(getattr(exported, name), getattr(run, name), err_msg=name)
    assert (exported.indices, exported.delay, exported.factor) == (run.indices, 1, run.factor)
    assert feedback_of(short_config(fmus[2], "norm-optimal"), 1.0) is None  # a law without feedback exports none


def test_the_run_figures_fit_their_labels_inside_fixed_margins_in_plain_numbers(finished_run, tmp_path):
    """The run's figures have no layout engine (fixed margins, in inches) and log axes labelled in plain numbers,
    not typeset powers of ten: every label, title and tick label still lies inside the figure, and no two axes'
    decorations overlap."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from pyilc.run.plots import plot_tracking
    from pyilc.run.rundir import RunFolder

    result, out = finished_run
    figure = result.history.plot("ocl-pd-beta")
    assert figure.get_layout_engine() is None
    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)
    labels = [t.get_text() for ax in figure.axes for t in ax.get_yticklabels(which="both") if t.get_text()]
    assert labels and all(float(text) > 0 for text in labels), labels  # "0.3", "1e-05": no "$10^{-1}$"
    inside = figure.bbox
    boxes = [ax.get_tightbbox(renderer) for ax in figure.axes]
    for box in boxes:
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1 and inside.y0 <= box.y0 and box.y1 <= inside.y1, box
    assert boxes[0].x1 <= boxes[1].x0  # the right panel's tick labels and y label clear the left panel
    plot_tracking(RunFolder(out), [m.trial for m in result.metrics], tmp_path / "t.png", {"tip_angle": "rad"})
    assert (tmp_path / "t.png").stat().st_size > 1000
