"""Where the 2-norm of the trial map comes from: the largest singular values
of the explicit trial map of the default law (angle factor frozen), and how
much of the top input singular vector's energy sits in the first 20 samples.
Usage: python examples/trial_map_edges.py [--factor F] [--step-sizes 0.002,0.005]"""

from __future__ import annotations

import argparse

import numpy as np

from pyilc.analysis.analyze import LiftedRun, identify
from pyilc.experiment.config import RunConfig
from pyilc.experiment.setup import build_law, open_plant, reference_trajectory
from pyilc.analysis.sensitivity import at_step_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factor", type=float, default=2.0, help="frozen angle factor 1 + cos b")
    parser.add_argument("--step-sizes", default="0.002,0.005",
                        help="step sizes / s (the map is built as a matrix: 1 ms takes minutes)")
    args = parser.parse_args()
    base = RunConfig()
    print("h / s | samples | singular values 1..3 | energy of the top input vector in its first 20 samples")
    for h in (float(x) for x in args.step_sizes.split(",")):
        config = at_step_size(base, h)
        with open_plant(config) as plant:
            lifted, law, recorded = identify(plant), build_law(config, plant), plant.recorded
        run = LiftedRun(lifted, reference_trajectory(config), tuple(config.plant.tracked), recorded)
        T = run.trial_map(law.with_factor(args.factor))
        _, s, vt = np.linalg.svd(T @ np.eye(T.shape[0]))
        print(f"{h:g} | {T.shape[0]} | {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g} | {np.sum(vt[0, :20] ** 2):.3f}")


if __name__ == "__main__":
    main()
