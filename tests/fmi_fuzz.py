"""Random FMI 2 or FMI 3 call sequences against a model of which calls are
legal (run by test_hardening.py in a subprocess, so a crash fails the test).
FMI 3 has no setupExperiment (its start time comes with
enterInitializationMode) and names the state functions FMUState.

Every call the model calls illegal must return an error status (raised by
fmpy as FMICallException); every legal one must succeed; outputs stay finite.

Usage: python tests/fmi_fuzz.py FMU EXAMPLES
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from fmpy.fmi1 import FMICallException  # noqa: E402

from fmu_driver import Driver  # noqa: E402

FMU = sys.argv[1]
EXAMPLES = int(sys.argv[2])
DRIVER = Driver(FMU)
RANGES = {v.name: (float(v.min) if v.min is not None else -math.inf, float(v.max) if v.max is not None else math.inf)
          for v in DRIVER.md.modelVariables if v.causality == "parameter"}
PARAMETERS = sorted(n for n in RANGES if n != "n_modes")

FMI3 = DRIVER.version == 3

values = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                   st.sampled_from([0.0, -1.0, 1e-3, 0.5, 1e7, 7e10, -7e10]))
operations = st.one_of(
    st.tuples(st.just("set_parameter"), st.sampled_from(PARAMETERS), values),
    st.tuples(st.just("set_modes"), st.integers(-3, 12)),
    st.tuples(st.just("set_input"), values),
    *([] if FMI3 else [st.tuples(st.just("setup"))]),
    st.tuples(st.just("enter")),
    st.tuples(st.just("exit")),
    st.tuples(st.just("step"), st.sampled_from([0.0, 1e-3, -1e-3, 0.5]), st.sampled_from([1e-3, 0.01, 0.0, -1e-3, math.nan])),
    st.tuples(st.just("get")),
    st.tuples(st.just("terminate")),
    st.tuples(st.just("reset")),
    st.tuples(st.just("state_round_trip")),
)


def legal_value(name: str, value: float) -> bool:
    lo, hi = RANGES[name]
    return math.isfinite(value) and lo <= value <= hi


def expect(ok: bool, call) -> None:
    try:
        call()
    except FMICallException:
        assert not ok, "a legal call was refused"
        return
    assert ok, "an illegal call was accepted"


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(operations, max_size=25))
def run(sequence):
    slave = DRIVER.instance(messages=[])
    state, time, setup_done = "instantiated", 0.0, False
    try:
        for op in sequence:
            kind = op[0]
            if kind == "set_parameter":
                _, name, value = op
                expect(state in ("instantiated", "init") and legal_value(name, value),
                       lambda: DRIVER.set(slave, **{name: value}))
            elif kind == "set_modes":
                expect(state in ("instantiated", "init") and 1 <= op[1] <= 8, lambda: DRIVER.set(slave, n_modes=op[1]))
            elif kind == "set_input":
                expect(state in ("instantiated", "init", "step") and math.isfinite(op[1]),
                       lambda: DRIVER.set(slave, tau=op[1]))
            elif kind == "setup":
                expect(state == "instantiated", lambda: slave.setupExperiment(startTime=0.0))
                setup_done = setup_done or state == "instantiated"
            elif kind == "enter":
                expect(state == "instantiated", slave.enterInitializationMode)
                if state == "instantiated":
                    state = "init"
            elif kind == "exit":
                expect(state == "init", slave.exitInitializationMode)
                if state == "init":
                    state = "step"
            elif kind == "step":
                _, offset, h = op
                ok = state == "step" and offset == 0.0 and math.isfinite(h) and h > 0
                expect(ok, lambda: slave.doStep(currentCommunicationPoint=time + offset, communicationStepSize=h))
                if ok:
                    time += h
            elif kind == "get":
                ok = state in ("init", "step", "terminated")
                expect(ok, lambda: DRIVER.get(slave, "tip_angle", "hub_angle"))
                if ok:
                    assert all(math.isfinite(v) for v in DRIVER.get(slave, "tip_angle", "hub_angle"))
            elif kind == "terminate":
                expect(state in ("init", "step"), slave.terminate)
                if state in ("init", "step"):
                    state = "terminated"
            elif kind == "reset":
                expect(True, slave.reset)
                state, time = "instantiated", 0.0
            elif kind == "state_round_trip" and FMI3:
                saved = slave.getFMUState()
                restored = slave.deserializeFMUState(slave.serializeFMUState(saved))
                slave.setFMUState(restored)
                slave.freeFMUState(restored)
                slave.freeFMUState(saved)
            elif kind == "state_round_trip":
                saved = slave.getFMUstate()
                blob = slave.serializeFMUstate(saved)
                restored = slave.deSerializeFMUstate(blob)
                slave.setFMUstate(restored)
                slave.freeFMUstate(restored)
                slave.freeFMUstate(saved)
    finally:
        slave.freeInstance()


if __name__ == "__main__":
    run()
    print("ok")
