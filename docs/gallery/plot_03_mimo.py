"""
Two inputs, two outputs
=======================

Two coupled tanks (the example plant ``coupled-tanks``, ``python -m
fmu_build example coupled-tanks``, pythonfmu): inflows ``q1`` and ``q2``
drive the levels ``h1`` and ``h2``, each following its own smooth sine. The
gains are numbers, so the same gain acts on every channel; the history has
an RMS error per tracked output.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import pyilc
from fmu_build.examples import build_example

work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402
import shutil  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
build_example("coupled-tanks", work)  # python -m fmu_build example coupled-tanks --out DIR
config = pyilc.from_dict({
    "trials": 15,
    "reference": {"kind": "smooth-sine", "amplitude": [0.5, 0.3], "period": [4.0, 2.0]},
    "plant": {"fmu": str(work / "CoupledTanks.fmu"), "inputs": ["q1", "q2"], "outputs": ["h1", "h2"],
              "step_size": 0.01, "stop_time": 4.0},
    "law": {"name": "ocl-pd", "psi1": 2.0, "phi1": 0.05, "psi2": 1.0, "phi2": 0.05, "lead_samples": 5,
            "q_cutoff_hz": 0.0},
})
history = pyilc.IlcRun(config, work / "run").run(progress=False, plots=False).history
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for name in history.outputs:
    rms, _ = history.per_output(name)
    ax.semilogy(history.trial + 1, rms, marker="o", label=name)
    print(f"{name}: RMS error {rms[0]:.3g} -> {rms[-1]:.3g} m")
ax.set_xlabel("trial")
ax.set_ylabel("RMS error / m")
ax.legend()
