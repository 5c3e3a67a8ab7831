"""
Learning inside another tool, and export
========================================

``build_learner`` makes the law an FMU: each simulation of ``system.ssp`` is
one trial. Ten simulations in the small fmpy master the project ships
(``examples/fmpy_master.py``), and in OMSimulator where it is installed, give
``pyilc run``'s learning curve. The store then exports the controller of its
next trial (``export_store``), a native FMU of its own.
"""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import pyilc
from fmu_build.builder import build_all
from fmu_build.flexible_arm import FLEXIBLE_ARM

sys.path.insert(0, str(Path(pyilc.__file__).parent.parent / "examples"))
from fmpy_master import ssp_simulation  # noqa: E402

TRIALS = 10
work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
build_all(FLEXIBLE_ARM, work / "build", versions=(2,))
config = pyilc.from_dict({"trials": TRIALS, "plant": {"fmu": str(work / "build" / "fmi2" / "FlexibleArm.fmu"),
                                                      "stop_time": 3.0}})
learner = pyilc.build_learner(config, work / "learner")
expected = pyilc.IlcRun(config, work / "run").run(progress=False, plots=False).history

(work / "fmpy").mkdir()
for i in range(TRIALS):
    simulation, step, stop = ssp_simulation(learner.ssp, work / f"ssp{i}")
    cwd = os.getcwd()
    os.chdir(work / "fmpy")  # the store, ilc_store, is in the working directory
    try:
        simulation.run(int(round(stop / step)))
    finally:
        os.chdir(cwd)
curves = {"pyilc run": expected.rms_error,
          "learner in fmpy_master": pyilc.read_store(work / "fmpy" / "ilc_store").history.rms_error}

omsimulator = os.environ.get("OMSIMULATOR") or shutil.which("OMSimulator")
if omsimulator:
    (work / "oms").mkdir()
    for _ in range(TRIALS):
        subprocess.run([omsimulator, f"--stopTime={stop:g}", str(learner.ssp)], cwd=work / "oms", check=True,
                       capture_output=True)
    curves["learner in OMSimulator"] = pyilc.read_store(work / "oms" / "ilc_store").history.rms_error
else:
    print("OMSimulator is not installed here (set OMSIMULATOR or put it on PATH): its curve is left out")
for name, rms in curves.items():
    print(f"{name}: RMS {rms[0]:.4g} -> {rms[-1]:.4g} rad; largest difference from pyilc run "
          f"{np.abs(rms / expected.rms_error - 1).max():.1e} relative")

fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for (name, rms), marker in zip(curves.items(), "osd"):
    ax.semilogy(np.arange(1, TRIALS + 1), rms, marker=marker, fillstyle="none", label=name)
ax.set_xlabel("trial")
ax.set_ylabel("RMS error / rad")
ax.legend()

# %%
# The controller of the trial the store would run next, exported with its system files.
export = pyilc.export_store(work / "fmpy" / "ilc_store", work / "export")
print("\n".join(f"wrote {path.relative_to(work)}" for path in [*export.fmus.values(), export.ssp]))
