"""
The arm demo
============

The default experiment, as ``make demo`` runs it: the paper's reference
sin(pi t / 3) on the flexible arm, 6 s at 1 ms, 30 trials of ``ocl-pd-beta``,
through the Python API instead of the command line.
"""

import tempfile
from pathlib import Path

import pyilc
from fmu_build.builder import build_all
from fmu_build.flexible_arm import FLEXIBLE_ARM

work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402
import shutil  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
build_all(FLEXIBLE_ARM, work / "build", versions=(2,))
config = pyilc.from_dict({"plant": {"fmu": str(work / "build" / "fmi2" / "FlexibleArm.fmu")}})
result = pyilc.IlcRun(config, work / "run").run(progress=False, plots=False)
summary = result.summary()
print(f"RMS error {summary.rms_first:.4g} -> {summary.rms_final:.4g} rad in {summary.trials} trials "
      f"({summary.reduction_vs_zero_input:.3g}x against {result.zero_input.rms_error:.4g} rad with no input)")

# %%
# The convergence figure is the run history's own ``plot()``.
figure = result.history.plot("ocl-pd-beta")
