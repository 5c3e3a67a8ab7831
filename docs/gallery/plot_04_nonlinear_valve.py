"""
A nonlinear plant
=================

A valve actuator (the example plant ``valve-actuator``, ``python -m
fmu_build example valve-actuator``, pythonfmu) with a dead zone, saturation
and a lag, and a flow that responds within the step. Its supply pressure is
an input the law does not drive, held by ``plant.fixed_inputs``. A PD-family
law learns it; norm-optimal ILC on pulse responses, which needs a linear
model, is refused before anything runs, with the reason. Then the chain that
works on such a plant: P-type ILC first, and norm-optimal ILC on the plant
linearised along each trial from its ``u_final.csv``.
"""

import tempfile
from pathlib import Path

import pyilc
from fmu_build.examples import build_example

work = Path(tempfile.mkdtemp(prefix="pyilc_gallery_"))
# sphinx_gallery_start_ignore
import atexit  # noqa: E402
import shutil  # noqa: E402

atexit.register(shutil.rmtree, work, True)  # the temporary folder goes when the docs build ends
# sphinx_gallery_end_ignore
build_example("valve-actuator", work)  # python -m fmu_build example valve-actuator --out DIR
data = {
    "trials": 30,
    "plant": {"fmu": str(work / "ValveActuator.fmu"), "inputs": ["i"], "outputs": ["q"], "record": ["x"],
              "step_size": 0.002, "stop_time": 4.0, "fixed_inputs": {"p_supply": 2e7}},
    "reference": {"kind": "smooth-sine", "amplitude": 4e-4, "period": 4.0},
    "law": {"psi1": 2000.0, "phi1": 0.0, "psi2": 1000.0, "phi2": 0.0, "lead_samples": 25, "q_cutoff_hz": 5.0},
}
result = pyilc.IlcRun(pyilc.for_law(data, "ocl-pd"), work / "ocl-pd").run(progress=False, plots=False)
h = result.history
print(f"ocl-pd: RMS flow error {h.rms_error[0]:.3g} -> {h.rms_error[-1]:.3g} m3/s "
      f"({h.rms_error[0] / h.rms_error[-1]:.3g}x)")
try:
    pyilc.IlcRun(pyilc.for_law(data, "norm-optimal"), work / "norm-optimal").run(progress=False, plots=False)
except pyilc.IdentificationError as exc:
    print(f"norm-optimal: refused: {exc}")
print("written by the refused run:", sorted(p.name for p in (work / "norm-optimal").glob("*"))
      if (work / "norm-optimal").exists() else "nothing")

# %%
figure = h.plot("ocl-pd")

# %%
# P-type ILC, then Newton-type norm-optimal ILC from its u_final.csv
# ------------------------------------------------------------------
# A flow inside the valve's continuous range after a 0.5 s blend from rest,
# at 20 ms: the valve cannot save its FMU states, so each linearisation
# simulates one whole trial per sample (N^2 steps), and a coarser grid keeps
# it short. P-type ILC starts from rest; ``law.options.linearisation = "trajectory"``
# with ``law.options.model_update = "every-trial"`` takes its last input as the warm start
# and linearises the valve along every trial.
import numpy as np  # noqa: E402

h, stop = 0.02, 4.0
t = np.arange(0.0, stop + h / 2, h)
x = np.clip(t / 0.5, 0.0, 1.0)
flow = (10 * x**3 - 15 * x**4 + 6 * x**5) * (2e-4 + 1e-4 * np.sin(2 * np.pi * t / stop))
np.savetxt(work / "flow.csv", np.column_stack([t, flow]), delimiter=",", header="time,q", comments="")
chain = {
    "trials": 30,
    "plant": {**data["plant"], "record": [], "step_size": h, "stop_time": stop},
    "reference": {"kind": "csv", "file": str(work / "flow.csv")},
    "law": {"name": "p", "psi1": 0.0, "phi1": 0.0, "psi2": 1000.0, "phi2": 0.0, "lead_samples": 0,
            "q_cutoff_hz": 0.0},
}
warm = pyilc.IlcRun(pyilc.from_dict(chain), work / "p").run(progress=False, plots=False)
newton = {**chain, "trials": 10,
          "law": {"name": "norm-optimal", "options": {"linearisation": "trajectory", "model_update": "every-trial"},
                  "initial_input_file": str(work / "p" / "u_final.csv")}}
learned = pyilc.IlcRun(pyilc.from_dict(newton), work / "newton").run(progress=False, plots=False)
for label, run in (("p, 30 trials", warm), ("newton, 10 more", learned)):
    after = run.history.rms_error_settled
    print(f"{label}: RMS flow error after 0.5 s {after[0]:.3g} -> {after[-1]:.3g} m3/s, "
          f"{run.history.experiments.sum()} experiments")
print("where the valve's model is zero (inside the dead zone), s:",
      learned.law_details["trajectory_model"]["inputs_that_move_nothing"])

# %%
figure = learned.history.plot("newton")
