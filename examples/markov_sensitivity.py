"""The tip's first Markov parameter, C A B of the velocity (rad/s^2 per N.m),
estimated from the FMU's pulse response as 2 g[1] / h^2, for every number of
modes and a few step sizes: the quantity the paper's convergence condition
(eq. 19) rests on. Usage: python examples/markov_sensitivity.py [--fmu PATH]"""

from __future__ import annotations

import argparse

from pyilc.analysis import identify
from pyilc.plant import FmuPlant, PlantOptions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="build/fmi2/FlexibleArm.fmu")
    args = parser.parse_args()
    print("h / ms | " + " | ".join(f"n_modes = {n}" for n in range(1, 9)))
    for h in (1e-3, 2e-3, 5e-3):
        row = []
        for n in range(1, 9):
            options = PlantOptions(step_size=h, stop_time=20 * h, parameters={"n_modes": n})
            with FmuPlant(args.fmu, options) as plant:
                row.append(identify(plant).markov_parameter("tip_angle"))
        print(f"{h * 1e3:g} | " + " | ".join(f"{x:+.3g}" for x in row))


if __name__ == "__main__":
    main()
