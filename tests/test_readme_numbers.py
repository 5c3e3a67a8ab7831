"""The README's results table is what the code gives today: each law's
default run on the default experiment, within 1 % (the settling trial
exactly), so the README cannot drift from the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pyilc.experiment.config import LAW_DEFAULTS, for_law
from pyilc.laws.registry import LAW_NAMES
from pyilc.run.runner import IlcRun

README = Path(__file__).parent.parent / "README.md"
MARKER = "<!-- results-table: checked by tests/test_readme_numbers.py -->"


def results_table() -> dict[str, list[str]]:
    """Law name -> the cells of its row in the README's results table."""
    text = README.read_text()
    lines = text[text.index(MARKER):].splitlines()[1:]
    rows = {}
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[re.match(r"`([^`]+)`", cells[0]).group(1)] = cells
    return rows


def number(cell: str) -> float:
    return float(cell.replace("*", "").rstrip("x"))


def test_the_table_has_every_law():
    assert list(results_table()) == list(LAW_NAMES)
    assert set(LAW_DEFAULTS) | {"norm-optimal"} == set(LAW_NAMES)


@pytest.mark.slow
@pytest.mark.parametrize("law", LAW_NAMES)
def test_each_row_is_what_the_law_gives_today(fmus, tmp_path, law):
    cells = results_table()[law]
    result = IlcRun(for_law({"plant": {"fmu": str(fmus[2])}}, law), tmp_path / law).run(progress=False)
    s = result.summary()
    assert s.trials == 30
    for column, value in ((2, s.rms_first), (3, s.rms_at_early_trial), (4, s.rms_final),
                          (5, s.reduction_vs_first), (6, s.reduction_vs_zero_input),
                          (8, result.metrics[-1].rms_error_after_half_s), (9, result.metrics[-1].max_abs_error)):
        assert number(cells[column]) == pytest.approx(value, rel=0.01), \
            f"{law}: column {column} says {cells[column]}, the run gives {value:.4g}"
    assert int(cells[7]) == s.settling_trial
    assert cells[10].startswith("none") == (s.largest_rise_after_trial_3 == 0.0)
