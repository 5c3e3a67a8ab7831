"""The Modelica package FlexibleArm, checked by a real Modelica compiler
(rumoca) and against the Python-built FMU.

Tolerances: the torque-pulse example has a piecewise-constant input that the
FMU represents exactly (zero-order hold on the 1 ms grid), so the two agree
to the accuracy of rumoca's integrator (rtol 1e-10; measured 6e-13 rad). The
PD example's torque is continuous; the FMU holds its input over each step,
so it is driven at 0.1 ms with the exact step averages of a cubic spline of
rumoca's torque: an O(h^2) representation error, measured 3.4e-9 rad
(8.6e-10 at 0.05 ms), checked at 1e-7 rad.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import rumoca
from scipy.interpolate import CubicSpline

from fmu_build.flexible_arm import FLEXIBLE_ARM
from fmu_build.variables import Causality
from fmu_driver import Driver, torque_pulse

ROOT = Path(__file__).parent.parent / "modelica"
PACKAGE = ROOT / "FlexibleArm"
TIGHT = rumoca.SimConfig(solver="rk-like", rtol=1e-10, atol=1e-12)


def load(name: str, **params):
    path = PACKAGE / (name.replace("FlexibleArm.", "").replace(".", "/") + ".mo")
    model = rumoca.Session(roots=[str(ROOT)]).load(str(path), model=name)
    return model.with_params(recompile=True, **params) if params else model


def columns(result) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t = np.asarray(result.time)
    keep = np.r_[True, np.diff(t) > 0]  # events repeat a time point
    return t[keep], {n: np.asarray(v)[keep] for n, v in zip(result.names, result.to_numpy())}


def every_class() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.mo"))


@pytest.mark.parametrize("path", every_class(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_file_parses_without_diagnostics(path):
    assert rumoca.validate(str(path)) == []


def test_package_order_lists_every_class():
    for folder in [PACKAGE, *[p for p in PACKAGE.iterdir() if p.is_dir()]]:
        listed = (folder / "package.order").read_text().split()
        present = sorted(p.stem for p in folder.glob("*.mo") if p.name != "package.mo") + \
            sorted(p.name for p in folder.iterdir() if p.is_dir())
        assert sorted(listed) == sorted(present), folder


@pytest.mark.parametrize("name", ["FlexibleArm.Arm", "FlexibleArm.Examples.TorquePulse",
                                  "FlexibleArm.Examples.PDTracking"])
def test_models_are_balanced(name):
    info = load(name).structure()
    assert info.is_balanced and info.is_matched
    assert info.n_equations == info.n_unknowns


def test_parameters_units_defaults_and_outputs_match_the_fmu():
    text = (PACKAGE / "Arm.mo").read_text()
    declared = {m.group(2): (m.group(3), m.group(4)) for m in re.finditer(
        r'parameter (Real|Integer) (\w+)\(([^)]*)\) = ([^ ;"]+)', text)}
    for v in FLEXIBLE_ARM.variables:
        if v.causality is Causality.PARAMETER:
            attributes, default = declared[v.name]
            assert float(default) == float(v.start), v.name
            if v.unit is not None:
                assert f'unit = "{v.unit.name}"' in attributes, v.name
    for v in FLEXIBLE_ARM.variables:
        if v.causality is Causality.INPUT:  # with the FMU's start value
            assert re.search(rf'input Real {v.name}\(unit = "{v.unit.name}", start = {v.start:g}\)', text), v.name
        if v.causality is Causality.OUTPUT:
            assert re.search(rf'output Real {v.name}\(unit = "{v.unit.name}"\)', text), v.name
    assert "experiment(StartTime = 0, StopTime = 6, Interval = 0.001)" in text


@pytest.mark.parametrize("n_modes", [3, 5])
def test_torque_pulse_example_matches_the_fmu(fmus, n_modes):
    model = load("FlexibleArm.Examples.TorquePulse", **({"arm.n_modes": n_modes} if n_modes != 3 else {}))
    t, r = columns(model.simulate(2.0, dt=1e-3, config=TIGHT))
    times = np.round(np.arange(2001) * 1e-3, 12)
    with Driver(fmus[2]) as d:
        fmu = d.simulate(times, torque_pulse(times, 0.1, 0.2, 1.0), n_modes=n_modes)
    for name in ("tip_angle", "hub_angle", "hub_speed", "tip_deflection"):
        modelica = np.interp(times, t, r[f"arm.{name}"])
        scale = np.abs(fmu[name]).max()
        np.testing.assert_allclose(modelica, fmu[name], rtol=0, atol=1e-9 * max(scale, 1.0), err_msg=name)


def test_pd_tracking_example_matches_the_fmu_driven_by_its_torque(fmus):
    t, r = columns(load("FlexibleArm.Examples.PDTracking").simulate(6.0, dt=1e-3, config=TIGHT))
    torque = CubicSpline(t, r["arm.tau"])
    h = 1e-4
    times = np.arange(int(round(6.0 / h)) + 1) * h
    averages = np.array([torque.integrate(a, b) for a, b in zip(times[:-1], times[1:])]) / h
    with Driver(fmus[2]) as d:
        fmu = d.simulate(times, np.r_[averages, averages[-1]])
    modelica = CubicSpline(t, r["arm.tip_angle"])(times)
    np.testing.assert_allclose(modelica, fmu["tip_angle"], rtol=0, atol=1e-7)


MARKOV_PROBE = """model MarkovProbe
  FlexibleArm.Arm arm;
  Real tip = arm.tip_accel_per_torque;
  Real hub = arm.hub_accel_per_torque;
equation
  arm.tau = 0;
  arm.tau_dist = 0;
end MarkovProbe;"""


@pytest.mark.parametrize("n_modes", [1, 3, 5])
def test_markov_parameters_match_the_fmu(fmus, n_modes):
    """Arm's tip_accel_per_torque and hub_accel_per_torque, computed by rumoca
    from the Modelica modal data, equal the FMU's calculated parameters."""
    model = rumoca.Session(roots=[str(ROOT)]).loads(MARKOV_PROBE, model="MarkovProbe")
    if n_modes != 3:
        model = model.with_params(recompile=True, **{"arm.n_modes": n_modes})
    result = model.simulate(0.002, dt=1e-3)
    with Driver(fmus[3]) as d:
        slave = d.instance()
        try:
            d.initialize(slave, n_modes=n_modes)
            tip, hub = d.get(slave, "tip_accel_per_torque", "hub_accel_per_torque")
        finally:
            slave.freeInstance()
    assert float(np.asarray(result["tip"])[0]) == pytest.approx(tip, rel=1e-9)
    assert float(np.asarray(result["hub"])[0]) == pytest.approx(hub, rel=1e-9)


def test_rumoca_cannot_simulate_arm_with_free_inputs_even_with_start_values():
    """Arm's inputs carry start = 0 (as the FMU's do), but rumoca 0.10.2 takes
    a top-level input's value only from a binding or ``inputs=``, and its
    ``inputs=`` is not implemented yet: Arm is simulated inside a model that
    drives its inputs (the examples). When this test fails, rumoca has
    learnt either, and Arm can be simulated standalone."""
    model = load("FlexibleArm.Arm")
    with pytest.raises(rumoca.SimulationError, match="input `tau` has neither a checked default nor a runtime value"):
        model.simulate(0.01, dt=1e-3)
    with pytest.raises(rumoca.SimulationError, match="not yet available"):
        model.simulate(0.01, dt=1e-3, inputs={"tau": 0.0, "tau_dist": 0.0})


def test_with_coulomb_friction_and_a_torque_limit_the_example_matches_the_fmu(fmus):
    """The 1 N.m pulse saturated at 0.4 N.m, then stopped by 0.05 N.m of Coulomb and 0.01 N.m.s/rad of viscous
    friction (the hub speed passes through the tanh's turn): rumoca's integration of Arm.mo against the FMU's
    error-controlled Lawson Runge-Kutta step (measured: 5.7e-11 rad)."""
    nonlinear = {"hub_coulomb": 0.05, "b_hub": 0.01, "tau_max": 0.4}
    model = load("FlexibleArm.Examples.TorquePulse", **{f"arm.{k}": v for k, v in nonlinear.items()})
    t, r = columns(model.simulate(2.0, dt=1e-3, config=TIGHT))
    times = np.round(np.arange(2001) * 1e-3, 12)
    with Driver(fmus[2]) as d:
        fmu = d.simulate(times, torque_pulse(times, 0.1, 0.2, 1.0), **nonlinear)
    assert np.sign(fmu["hub_speed"]).min() < 0 < np.sign(fmu["hub_speed"]).max()  # it turned back
    for name in ("tip_angle", "hub_angle"):
        np.testing.assert_allclose(np.interp(times, t, r[f"arm.{name}"]), fmu[name], rtol=0, atol=1e-6,
                                   err_msg=name)
