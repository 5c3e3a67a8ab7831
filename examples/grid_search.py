"""How the shipped default gains were chosen: a grid search over an
open-closed-loop PD law (by default the paper's, with the angle factors) on
the FMU itself.

For every grid point it runs 30 trials of the default experiment and keeps
the points whose tip RMS error does not rise after trial 3; it prints them
sorted by the reduction from trial 1 to trial 30. Takes about 2 minutes
per 100 points. ``--law ocl-pd`` searches the law without the angle term.
`pyilc tune` is the robust, smaller search that chose the shipped defaults.

Usage: python examples/grid_search.py [--fmu build/fmi2/FlexibleArm.fmu]
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from pyilc.config import RunConfig
from pyilc.laws import PDGains, TrialData, make_pd_law
from pyilc.plant import FmuPlant
from pyilc.reference import reference_signal
from pyilc.runner import plant_options
from pyilc.signals import ZeroPhaseLowPass

GRID = {
    "feedback (psi1, phi1)": [(0.5, 0.02), (1.0, 0.05)],
    "psi2": [0.0, 0.3],
    "phi2": [0.1, 0.15, 0.2, 0.3],
    "lead_samples": [300, 450, 600],
    "q_cutoff_hz": [1.0, 1.5, 2.0],
}


def rms_per_trial(plant: FmuPlant, law, y_d: np.ndarray, trials: int) -> list[float]:
    history, rms = [], []
    for _ in range(trials):
        trial = plant.run_trial(law.feedforward(history, len(y_d)), law.feedback(history, y_d))
        y = trial.output("tip_angle")
        e = y_d - y
        rms.append(float(np.sqrt(np.mean(e ** 2))))
        if not np.isfinite(rms[-1]) or rms[-1] > 100:
            break
        history.append(TrialData(trial.u, y, e))
    return rms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="build/fmi2/FlexibleArm.fmu")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--law", default="ocl-pd-beta", choices=["ocl-pd", "ocl-pd-beta"])
    args = parser.parse_args()
    config = RunConfig()
    config.plant.fmu = args.fmu
    options = plant_options(config)
    y_d = reference_signal(config.reference, options.time_grid())
    h = options.step_size
    results = []
    with FmuPlant(args.fmu, options) as plant:
        for (psi1, phi1), psi2, phi2, lead_samples, fc in itertools.product(*GRID.values()):
            law = make_pd_law(args.law, PDGains(psi1, phi1, psi2, phi2), h, lead_samples,
                              q_filter=ZeroPhaseLowPass(fc, h))
            rms = rms_per_trial(plant, law, y_d, args.trials)
            if len(rms) < args.trials:
                continue
            rises = [k + 2 for k in range(2, len(rms) - 1) if rms[k + 1] > rms[k]]  # 1-based trials
            results.append((rms[0] / rms[-1], rms[-1], psi1, phi1, psi2, phi2, lead_samples, fc, rises))
    print("reduction  final_rms  psi1  phi1  psi2  phi2  lead  q_cutoff_hz")
    for r in sorted((r for r in results if not r[-1]), reverse=True)[:10]:
        print(f"{r[0]:9.3g}  {r[1]:9.3g}  {r[2]:4g}  {r[3]:4g}  {r[4]:4g}  {r[5]:4g}  {r[6]:4d}  {r[7]:g}")


if __name__ == "__main__":
    main()
