"""
A nonlinear plant
=================

A valve actuator (``examples/plants/valve_actuator.py``, pythonfmu) with a
dead zone, saturation and a lag, and a flow that responds within the step.
Its supply pressure is an input the law does not drive, held by
``plant.fixed_inputs``. A PD-family law learns it; norm-optimal ILC, which
needs a linear model, is refused before anything runs, with the reason.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import pyilc

PLANTS = Path(pyilc.__file__).parent.parent / "examples" / "plants"
work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402
import shutil  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(PLANTS / "valve_actuator.py"),
                "--dest", str(work)], check=True, capture_output=True)
data = {
    "trials": 30,
    "plant": {"fmu": str(work / "ValveActuator.fmu"), "inputs": ["i"], "outputs": ["q"], "record": ["x"],
              "disturbance": "", "step_size": 0.002, "stop_time": 4.0, "fixed_inputs": {"p_supply": 2e7}},
    "reference": {"kind": "smooth-sine", "amplitude": 4e-4, "period": 4.0},
    "law": {"psi1": 2000.0, "phi1": 0.0, "psi2": 1000.0, "phi2": 0.0, "lead_samples": 25, "q_cutoff_hz": 5.0},
}
result = pyilc.IlcRun(pyilc.for_law(data, "ocl-pd"), work / "ocl-pd").run(progress=False, plots=False)
h = result.history
print(f"ocl-pd: RMS flow error {h.rms_error[0]:.3g} -> {h.rms_error[-1]:.3g} m3/s "
      f"({h.rms_error[0] / h.rms_error[-1]:.3g}x)")
try:
    pyilc.IlcRun(pyilc.for_law(data, "norm-optimal"), work / "norm-optimal").run(progress=False, plots=False)
except pyilc.ConfigError as exc:
    print(f"norm-optimal: refused: {exc}")
print("written by the refused run:", sorted(p.name for p in (work / "norm-optimal").glob("*"))
      if (work / "norm-optimal").exists() else "nothing")

# %%
figure = h.plot("ocl-pd")
