"""The tip's first Markov parameter CB (C A B of the velocity, rad/s^2 per
N.m) for every number of modes: the exact value of the truncated model (the
FMU's calculated parameter ``tip_accel_per_torque``, from its modal data)
and, beside it, the sampled estimate 2 g[1] / h^2 from the pulse response at
a few step sizes with its error. CB is what the paper's convergence
condition (eq. 19) rests on once it is read for the velocity.
Usage: python examples/markov_sensitivity.py [--fmu PATH]"""

from __future__ import annotations

import argparse

from pyilc.analysis.analyze import MARKOV_VARIABLES, identify
from pyilc.plant import FmuPlant
from pyilc.experiment.arm import arm_plant_options

MODES = range(1, 9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="build/fmi2/FlexibleArm.fmu")
    args = parser.parse_args()
    name = MARKOV_VARIABLES["tip_angle"]
    exact = {}
    estimates = {}
    for h in (1e-3, 2e-3, 5e-3):
        for n in MODES:
            options = arm_plant_options(step_size=h, stop_time=20 * h, parameters={"n_modes": n})
            with FmuPlant(args.fmu, options) as plant:
                exact[n] = plant.real_values([name])[name]
                estimates[h, n] = identify(plant).markov_parameter("tip_angle")
    print("| | " + " | ".join(f"{n} mode{'s' if n > 1 else ''}" for n in MODES) + " |")
    print("| --- |" + " --- |" * len(MODES))
    print("| exact CB | " + " | ".join(f"{exact[n]:+.3g}" for n in MODES) + " |")
    for h in (1e-3, 2e-3, 5e-3):
        print(f"| 2 g[1]/h^2 at {h * 1e3:g} ms | "
              + " | ".join(f"{estimates[h, n]:+.3g} ({100 * (estimates[h, n] / exact[n] - 1):+.0f} %)" for n in MODES)
              + " |")


if __name__ == "__main__":
    main()
