"""The results tables of the README and the docs are what the code gives
today: each law's default run on the default experiment (docs/results.md)
and on the nonlinear arm (docs/guide/nonlinear-arm.md), within 1 % (the
settling trial exactly); the README's headline rows are those tables' cells.
So neither can drift from the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pyilc.experiment.config import LAW_DEFAULTS, for_law
from pyilc.laws.registry import LAW_NAMES
from pyilc.run.runner import IlcRun

ROOT = Path(__file__).parent.parent
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results.md"
NONLINEAR_PAGE = ROOT / "docs" / "guide" / "nonlinear-arm.md"
MARKER = "<!-- results-table: checked by tests/test_readme_numbers.py -->"
HEADLINE_MARKER = "<!-- headline-table: checked by tests/test_readme_numbers.py -->"
NONLINEAR_MARKER = "<!-- nonlinear-arm-table: checked by tests/test_readme_numbers.py -->"
NONLINEAR_ARM = {"hub_coulomb": 0.05, "b_hub": 0.01, "tau_max": 0.4}
"""The nonlinear arm of the docs: Coulomb and viscous friction at the hub, the motor's torque limit."""


def results_table(marker: str = MARKER, page: Path = RESULTS) -> dict[str, list[str]]:
    """Law name -> the cells of its row in ``page``'s table after ``marker``."""
    text = page.read_text()
    lines = text[text.index(marker):].splitlines()[1:]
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
                          (8, result.metrics[-1].rms_error_settled), (9, result.metrics[-1].max_abs_error)):
        assert number(cells[column]) == pytest.approx(value, rel=0.01), \
            f"{law}: column {column} says {cells[column]}, the run gives {value:.4g}"
    assert int(cells[7]) == s.settling_trial
    assert cells[10].startswith("none") == (s.largest_rise_after_trial_3 == 0.0)


def test_the_nonlinear_arm_table_has_every_law():
    assert list(results_table(NONLINEAR_MARKER, NONLINEAR_PAGE)) == list(LAW_NAMES)


def test_the_readme_headline_rows_are_the_results_table_s():
    """trial 1, trial 30, vs trial 1 and vs no input of each headline row equal the results table's cells."""
    full = results_table()
    headline = results_table(HEADLINE_MARKER, README)
    assert set(headline) <= set(full) and len(headline) >= 3
    for law, cells in headline.items():
        assert [number(c) for c in cells[1:]] == [number(full[law][i]) for i in (2, 4, 5, 6)], law


@pytest.mark.slow
@pytest.mark.parametrize("law", LAW_NAMES)
def test_each_nonlinear_arm_row_is_what_the_law_gives_today(fmus, tmp_path, law):
    from pyilc.errors import IdentificationError
    cells = results_table(NONLINEAR_MARKER, NONLINEAR_PAGE)[law]
    config = for_law({"plant": {"fmu": str(fmus[2]), "parameters": NONLINEAR_ARM}}, law)
    if cells[1] == "refused":
        with pytest.raises(IdentificationError, match="pulses of 1 N.m and 2 N.m on input tau differ by 50%"):
            IlcRun(config, tmp_path / law).run(progress=False)
        return
    result = IlcRun(config, tmp_path / law).run(progress=False)
    s = result.summary()
    assert s.trials == 30 and s.rms_zero_input == pytest.approx(0.707, rel=1e-3)
    if law in ("ocl-pd", "ocl-pd-beta"):  # the README: below 0.2 rad from trial 16 without the angle factors, 8 with
        below = [m.trial + 1 for m in result.metrics if m.rms_error < 0.2]
        assert below == list(range({"ocl-pd": 16, "ocl-pd-beta": 8}[law], 31))
    for column, value in ((1, s.rms_first), (2, s.rms_at_early_trial), (3, s.rms_final), (4, s.reduction_vs_first),
                          (5, s.reduction_vs_zero_input)):
        assert number(cells[column]) == pytest.approx(value, rel=0.01), \
            f"{law}: column {column} says {cells[column]}, the run gives {value:.4g}"
    assert int(cells[6]) == s.settling_trial
