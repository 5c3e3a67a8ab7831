"""FMI 3 arrays sized by structural parameters, as vendors declare them:
the example plant ``state-space-sized`` (pythonfmu3; x' = A x + B u,
y = C x, ``u``, ``y``, ``x0``, ``A``, ``B``, ``C`` sized by the UInt64
structural parameters ``n``, ``m``, ``r``, 3 each). pyilc takes each size
from the structural parameter's start, or from ``plant.parameters``, which
it sets in Configuration Mode; the trials equal the closed form at both
sizes; norm-optimal ILC learns >= 100x in 10 trials on the whole arrays and
on one element with the others held; a size that is not one is refused by
name."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete, dlsim

from pyilc.errors import PlantError
from pyilc.experiment.config import from_dict
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.experiment.arm import arm_plant_options
from pyilc.run.runner import IlcRun

H, STOP = 0.01, 3.0


def default_matrices(n, m, r):
    """The plant's defaults, written again here from its docstring's description (poles -1 .. -n)."""
    a = np.zeros((n, n))
    for i in range(n):
        a[i, i] = -(i + 1.0)
        if i:
            a[i, i - 1] = 0.5
    b, c = np.zeros((n, m)), np.zeros((r, n))
    for i in range(min(n, m)):
        b[i, i] = 1.0
    for i in range(1, min(n, m + 1)):
        b[i, i - 1] = 0.2
    for i in range(min(r, n)):
        c[i, i] = 1.0
    for i in range(min(r, n - 1)):
        c[i, i + 1] = 0.25
    return a, b, c


def closed_form(u: np.ndarray, a, b, c) -> np.ndarray:
    """y on the grid for u (N+1, m) held over each step from x(0) = 0: scipy's zero-order hold and dlsim."""
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((c.shape[0], b.shape[1]))), H, method="zoh")
    return dlsim((ad, bd, cd, dd, H), u)[1]


@pytest.fixture(scope="module")
def sized_fmu(tmp_path_factory):
    from fmu_build.examples import build_example
    return build_example("state-space-sized", tmp_path_factory.mktemp("sized"))[0]


def options(fmu, **plant) -> PlantOptions:
    return arm_plant_options(**{"fmu": str(fmu), "record": [], "disturbance": "", "step_size": H, "stop_time": STOP,
                           **plant})


@pytest.mark.parametrize("sizes", [{}, {"n": 2, "m": 2, "r": 1}, {"n": 4, "m": 1, "r": 2}],
                         ids=["the starts", "set 2 2 1", "set 4 1 2"])
def test_the_trials_equal_the_closed_form_at_the_size_the_structural_parameters_give(sized_fmu, sizes):
    n, m, r = (sizes.get(k, 3) for k in "nmr")
    a, b, c = default_matrices(n, m, r)
    plant = options(sized_fmu, inputs=[f"u[{i + 1}]" for i in range(m)], tracked=[f"y[{i + 1}]" for i in range(r)],
                    parameters=dict(sizes))
    t = plant.time_grid()
    u = np.column_stack([np.sin((i + 1) * t) for i in range(m)])
    with FmuPlant(sized_fmu, plant) as fmu:
        trial = fmu.run_trial(u)
        again = fmu.run_trial(u)  # rewound by a reset, the sizes set again in Configuration Mode
    held = np.vstack([u[:-1], u[-2:-1]])  # the last sample's input is never stepped
    np.testing.assert_allclose(trial.outputs, closed_form(held, a, b, c), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(again.outputs, trial.outputs)


def test_a_configuration_naming_the_arrays_means_the_elements_the_sizes_give(sized_fmu):
    data = {"plant": {"fmu": str(sized_fmu), "inputs": ["u"], "outputs": ["y"], "record": [], "disturbance": "",
                      "step_size": H, "stop_time": STOP},
            "law": {"name": "norm-optimal"}}
    config = from_dict(data)
    assert config.plant.inputs == ["u[1]", "u[2]", "u[3]"] and config.plant.tracked == ["y[1]", "y[2]", "y[3]"]
    data["plant"]["parameters"] = {"m": 2, "r": 4}
    config = from_dict(data)
    assert config.plant.inputs == ["u[1]", "u[2]"] and config.plant.tracked == ["y[1]", "y[2]", "y[3]", "y[4]"]


def run_config(fmu, **plant) -> dict:
    return {"trials": 10,
            "plant": {"fmu": str(fmu), "record": [], "disturbance": "", "step_size": H, "stop_time": STOP, **plant},
            "reference": {"kind": "smooth-sine"}, "law": {"name": "norm-optimal"}}


def test_norm_optimal_learns_the_whole_arrays_and_one_element_with_the_others_held(sized_fmu, tmp_path):
    whole = run_config(sized_fmu, inputs=["u"], outputs=["y"])
    whole["reference"] = {"kind": "smooth-sine", "amplitude": [0.5, 0.3, 0.2], "period": [3.0, 1.5, 3.0]}
    h = IlcRun(from_dict(whole), tmp_path / "whole").run(progress=False, plots=False).history
    assert len(h) == 10 and h.rms_error[0] / h.rms_error[-1] >= 100, list(h.rms_error)
    one = run_config(sized_fmu, inputs=["u[2]"], outputs=["y[2]"], fixed_inputs={"u[1]": 0.2, "u[3]": -0.1})
    result = IlcRun(from_dict(one), tmp_path / "one").run(progress=False, plots=False)
    h = result.history
    assert len(h) == 10 and h.rms_error[0] / h.rms_error[-1] >= 100, list(h.rms_error)
    # the held elements act: the learned u[2] differs from the one learned with them at zero
    free = run_config(sized_fmu, inputs=["u[2]"], outputs=["y[2]"])
    IlcRun(from_dict(free), tmp_path / "free").run(progress=False, plots=False)
    assert (tmp_path / "one" / "u_final.csv").read_text() != (tmp_path / "free" / "u_final.csv").read_text()


@pytest.mark.parametrize("value,message", [
    (0, r"r = 0 \(plant.parameters\) sizes C: it must be a whole number from 1 to 1,000,000$"),
    (1.5, r"r = 1.5 \(plant.parameters\) sizes C: it must be a whole number from 1 to 1,000,000$"),
    ("two", r"r = 'two' \(plant.parameters\) sizes C: it must be a whole number from 1 to 1,000,000$"),
    (10**7, r"r = 10000000 \(plant.parameters\) sizes C: it must be a whole number from 1 to 1,000,000$"),
])
def test_a_size_that_is_not_one_is_refused_by_name(sized_fmu, value, message):
    plant = options(sized_fmu, inputs=["u[1]"], tracked=["y[1]"], parameters={"r": value})
    with pytest.raises(PlantError, match=message):
        FmuPlant(sized_fmu, plant)
