"""Every build reproduces the checked-in reference outputs (fmi-cross-check
layout, regenerated only by ``make reference``)."""

from __future__ import annotations

import numpy as np
from fmpy import read_csv
from fmpy.util import validate_result

from make_reference import MODEL, OUTPUTS, read_options, reference_dir, simulate


def test_reference_files_are_complete(fmu):
    version = 2 if fmu.parent.name == "fmi2" else 3
    directory = reference_dir(version)
    for suffix in ("_in.csv", "_ref.csv", "_ref.opt"):
        assert (directory / f"{MODEL}{suffix}").is_file(), suffix
    opts = read_options(directory)
    assert opts["StopTime"] > opts["StartTime"] and opts["StepSize"] > 0


def test_simulation_matches_reference(fmu):
    version = 2 if fmu.parent.name == "fmi2" else 3
    directory = reference_dir(version)
    reference = read_csv(str(directory / f"{MODEL}_ref.csv"))
    result = simulate(fmu, directory)
    np.testing.assert_allclose(result["time"], reference["time"], rtol=0, atol=1e-12)
    for name in OUTPUTS:
        scale = np.abs(reference[name]).max()
        assert scale > 0, name
        np.testing.assert_allclose(result[name], reference[name], rtol=1e-10, atol=1e-12 * scale, err_msg=name)
    assert validate_result(result, reference) == 0
