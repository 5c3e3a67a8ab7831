"""Bad input returns an FMI error with a logged message naming the value:
never a crash, never a silent NaN. Each case runs in its own subprocess so
that a crash would show up as a failed test, not a dead test session."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SCRIPT = textwrap.dedent("""
    import json, math, sys
    sys.path.insert(0, {tests!r})
    from fmu_driver import Driver
    from fmpy.fmi1 import FMICallException

    messages = []
    outcome = {{"error": None}}
    d = Driver({fmu!r})
    s = d.instance(messages=messages)
    try:
        {body}
    except FMICallException as exc:
        outcome["error"] = str(exc)
    outcome["messages"] = [m for _, m in messages]
    outcome["status"] = [st for st, _ in messages]
    print(json.dumps(outcome))
""")


def run_case(fmu: Path, body: str) -> dict:
    code = SCRIPT.format(tests=str(Path(__file__).parent), fmu=str(fmu),
                         body=textwrap.indent(textwrap.dedent(body).strip(), " " * 4).strip())
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, f"crashed ({proc.returncode}):\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


PARAMETER_CASES = [
    ("L", -1.0, "L = -1 is below its minimum"),
    ("L", 0.0, "L = 0 is below its minimum"),
    ("E", 0.0, "E = 0 is below its minimum"),
    ("E", -7e10, "E = -70000000000 is below its minimum"),
    ("d", float("nan"), "d = nan is not a finite number"),
    ("zeta", 2.0, "zeta = 2 is above its maximum 1"),
    ("m_tip", float("inf"), "m_tip = inf is not a finite number"),
    ("hub_coulomb", -0.05, "hub_coulomb = -0.050000000000000003 is below its minimum 0 N.m"),
    ("hub_coulomb", float("nan"), "hub_coulomb = nan is not a finite number"),
    ("coulomb_speed", 0.0, "coulomb_speed = 0 is below its minimum 9.9999999999999995e-07 rad/s"),
    ("tau_max", -0.4, "tau_max = -0.40000000000000002 is below its minimum 0 N.m"),
    ("tau_max", float("nan"), "tau_max = nan is not a finite number"),
]


@pytest.mark.parametrize("name,value,message", PARAMETER_CASES, ids=[f"{c[0]}={c[1]}" for c in PARAMETER_CASES])
def test_non_physical_parameter_is_refused(fmu, name, value, message):
    out = run_case(fmu, f"d.set(s, {name}=float({str(value)!r}))")
    assert out["error"] is not None
    assert any(message in m for m in out["messages"]), out["messages"]


@pytest.mark.parametrize("value,message", [(0, "below its minimum 1"), (9, "above its maximum 8"),
                                           (-3, "below its minimum 1")])
def test_n_modes_out_of_range_is_refused(fmu, value, message):
    out = run_case(fmu, f"d.set(s, n_modes={value})")
    assert out["error"] is not None
    assert any(f"n_modes = {value} is {message}" in m for m in out["messages"]), out["messages"]


def test_nan_input_is_refused_and_the_state_stays_finite(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        try:
            d.set(s, tau=float("nan"))
        except FMICallException as exc:
            outcome["set_error"] = str(exc)
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        outcome["tip"] = d.get(s, "tip_angle")[0]
    """)
    assert "set_error" in out
    assert any("tau = nan is not a finite number" in m for m in out["messages"])
    assert out["tip"] == 0.0


def test_step_before_initialisation_is_refused(fmu):
    out = run_case(fmu, "s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)")
    assert out["error"] is not None
    assert any("DoStep must not be called in state Instantiated" in m for m in out["messages"]), out["messages"]


@pytest.mark.parametrize("h", ["0.0", "-1e-3", "float('nan')"])
def test_bad_step_size_is_refused(fmu, h):
    out = run_case(fmu, f"""
        d.initialize(s)
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize={h})
    """)
    assert out["error"] is not None
    assert any("communicationStepSize" in m and "must be positive" in m for m in out["messages"])


def test_step_from_the_wrong_time_is_refused(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        s.doStep(currentCommunicationPoint=0.5, communicationStepSize=1e-3)
    """)
    assert out["error"] is not None
    assert any("currentCommunicationPoint = 0.5 does not match" in m for m in out["messages"])


def test_setting_an_output_or_a_fixed_parameter_in_step_mode_is_refused(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        try:
            d.set(s, tip_angle=1.0)
        except FMICallException:
            outcome["output"] = True
        d.set(s, L=0.5)
    """)
    assert out.get("output") and out["error"] is not None
    assert any("tip_angle is not settable" in m for m in out["messages"])
    assert any("L cannot be set in state StepMode" in m for m in out["messages"])


def test_unknown_value_reference_is_refused(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        (s.getReal if d.version == 2 else s.getFloat64)([9999])
    """)
    assert out["error"] is not None
    assert any("unknown value reference 9999" in m for m in out["messages"])


def test_garbage_fmu_state_is_refused(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        if d.version == 2:
            s.deSerializeFMUstate(b"x" * 16)
        else:
            s.deserializeFMUState(b"x" * 16)
    """)
    assert out["error"] is not None
    assert any("too short for an FMU state" in m for m in out["messages"])


def test_an_error_leaves_the_instance_usable_after_reset(fmu):
    out = run_case(fmu, """
        d.initialize(s)
        try:
            s.doStep(currentCommunicationPoint=0.5, communicationStepSize=1e-3)
        except FMICallException:
            pass
        s.reset()
        d.initialize(s)
        d.set(s, tau=1.0)
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        outcome["hub"] = d.get(s, "hub_angle")[0]
    """)
    assert out["error"] is None and out["hub"] > 0
