"""
Any FMU
=======

An FMU that is not ours: a mass-spring-damper written in Python and exported
with pythonfmu (the example plant ``mass-spring-damper``, ``python -m
fmu_build example mass-spring-damper``: input ``F``, outputs ``x`` and
``v``), learning a CSV reference. The configuration names the FMU's signals
and gives the gains in its units.
"""

import tempfile
from pathlib import Path

import numpy as np

import pyilc
from fmu_build.examples import build_example

work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402
import shutil  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
build_example("mass-spring-damper", work)  # python -m fmu_build example mass-spring-damper --out DIR

t = np.linspace(0.0, 5.0, 51)  # the reference at 0.1 s stamps, interpolated onto the 10 ms grid
np.savetxt(work / "x_reference.csv", np.column_stack([t, 0.05 * (1 - np.cos(2 * np.pi * t / 5))]),
           delimiter=",", header="time,x", comments="")
config = pyilc.from_dict({
    "trials": 15,
    "plant": {"fmu": str(work / "MassSpringDamper.fmu"), "inputs": ["F"], "outputs": ["x"], "record": ["v"],
              "step_size": 0.01, "stop_time": 5.0},
    "reference": {"kind": "csv", "file": str(work / "x_reference.csv")},
    "law": {"name": "ocl-pd-beta", "psi1": 1.0, "phi1": 0.5, "psi2": 2.0, "phi2": 1.0, "lead_samples": 20,
            "q_cutoff_hz": 2.0},
})
result = pyilc.IlcRun(config, work / "run").run(progress=False, plots=False)
print(f"RMS error of x: {result.history.rms_error[0]:.3g} -> {result.history.rms_error[-1]:.3g} m")

# %%
# The first and the last trial against the reference, read from the run folder.
import matplotlib.pyplot as plt  # noqa: E402

from pyilc.run.rundir import RunFolder  # noqa: E402

folder = RunFolder(work / "run")  # a trial's own arrays and those every trial shares (time, reference)
last = folder.load_trial(int(result.history.trial[-1]))
first = folder.load_trial(0)
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.plot(last["time"], last["reference"][:, 0], "k--", label="reference")
ax.plot(first["time"], first["y"][:, 0], label="trial 1")
ax.plot(last["time"], last["y"][:, 0], label=f"trial {len(result.history)}")
ax.set_xlabel("time / s")
ax.set_ylabel("x / m")
ax.legend()
