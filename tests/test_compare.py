"""``compare_laws``: several laws on one plant as a typed result, whose tables
are each run's own records, whose figure draws every law, and which keeps
a law that was refused (why) apart from the rest."""

from __future__ import annotations

import csv

import pytest

from pyilc.run.compare import Comparison, compare_laws
from pyilc.run.history import RunHistory


@pytest.fixture(scope="module")
def comparison(fmus, tmp_path_factory) -> tuple[Comparison, object]:
    out = tmp_path_factory.mktemp("compare")
    data = {"trials": 3, "settled_after_s": 0.4,
            "plant": {"fmu": str(fmus[2]), "stop_time": 1.0, "input_rate_max": 50.0},
            "law": {"lead_samples": 50}}
    seen = []
    result = compare_laws(data, ["pd", "p", "gradient-cg"], out, plots=False,
                          on_result=lambda name, run: seen.append((name, len(run.history))))
    return result, out, seen


def test_each_law_is_run_and_a_refused_one_is_named_with_why(comparison):
    result, out, seen = comparison
    assert list(result.results) == ["pd", "p"] and result.unit == "rad"
    assert result.failures["gradient-cg"].startswith("not run: plant.input_rate_max = 50.0: gradient-cg does not "
                                                    "take a rate limit")
    assert seen == [("pd", 3), ("p", 3)]  # as each finished
    assert not (out / "gradient-cg").exists()


def test_the_tables_are_each_runs_own_records(comparison, tmp_path):
    result, out, _ = comparison
    written = result.to_csv(tmp_path)
    assert [p.name for p in written] == ["compare.csv", "compare_summary.csv"]
    rows = list(csv.DictReader(written[0].open()))
    for name in ("pd", "p"):
        history = RunHistory.from_csv(out / name / "history.csv")
        mine = [r for r in rows if r["law"] == name]
        assert [float(r["rms_error"]) for r in mine] == list(history.rms_error)
        assert [float(r["max_abs_error"]) for r in mine] == list(history.max_abs_error)
        assert history.settled_after_s == 0.4  # the configuration's, which compare.csv's settled column carries
        assert [float(r["rms_error_after_0.4s"]) for r in mine] == list(history.rms_error_settled)
    summary = {r["law"]: r for r in csv.DictReader(written[1].open())}
    assert float(summary["p"]["rms_final"]) == result.results["p"].history.rms_error[-1]


def test_the_figure_draws_every_law_and_the_table_every_law_a_line(comparison):
    result, _, _ = comparison
    figure = result.plot()
    max_axis, rms_axis = figure.axes
    assert [line.get_label() for line in max_axis.lines] == ["pd", "p"]
    assert list(max_axis.lines[1].get_ydata()) == list(result.results["p"].history.max_abs_error)
    assert len(rms_axis.lines) == 4  # RMS and RMS after settled_after_s of each law
    assert rms_axis.get_title() == "RMS error per trial (dotted: after the first 0.4 s)"
    table = result.table().splitlines()
    assert [line.split()[0] for line in table[1:3]] == ["pd", "p"] and table[-1].startswith("(RMS errors in rad")
