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

from pyilc.experiment.config import RunConfig
from pyilc.run.tune import tune

GRID = {
    ("psi1", "phi1"): [(0.5, 0.02), (1.0, 0.05)],
    "psi2": [0.0, 0.3],
    "phi2": [0.1, 0.15, 0.2, 0.3],
    "lead_samples": [300, 450, 600],
    "q_cutoff_hz": [1.0, 1.5, 2.0],
}
"""(psi1, phi1) pairs and the other law keys; each point is evaluated by
pyilc.run.tune on the nominal arm alone."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="build/fmi2/FlexibleArm.fmu")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--law", default="ocl-pd-beta", choices=["ocl-pd", "ocl-pd-beta"])
    args = parser.parse_args()
    config = RunConfig()
    config.plant.fmu = args.fmu
    config.law.name = args.law
    candidates = [c for c in tune(config, [], GRID, args.trials) if c.monotone]
    print("reduction  final_rms  psi1  phi1  psi2  phi2  lead  q_cutoff_hz")
    for c in sorted(candidates, key=lambda c: -c.reduction)[:10]:
        v = c.values
        print(f"{c.reduction:9.3g}  {c.worst_final_rms:9.3g}  {v['psi1']:4g}  {v['phi1']:4g}  {v['psi2']:4g}  "
              f"{v['phi2']:4g}  {v['lead_samples']:4d}  {v['q_cutoff_hz']:g}")


if __name__ == "__main__":
    main()
