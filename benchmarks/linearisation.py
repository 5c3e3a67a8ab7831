"""What one linearisation along a trial costs (``law.linearisation =
"trajectory"``, ``linearise_along`` as the law calls it: the change and the
scheme chosen from measured error, then the changed trials): the friction
arm at 5 ms over 6 s (N = 1200, N(N+1)/2 = 720,600 changed steps per
difference; it takes central ones), on one core and shared out over the
processors, against the FMU's own cost of the same steps (a compiled trial's
wall time per step, times the steps); and a trial of the friction arm against
one of the linear arm, whose step is exact. Ratios within one run.

    python -m benchmarks.linearisation [--tiny] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from pyilc.model.trajectory import linearise_along, worker_count
from pyilc.plant import FmuPlant
from pyilc.experiment.arm import arm_plant_options

TARGETS = {
    "vs_fmu_one_core": 1.5,  # one linearisation on one core within 1.5x of the FMU's own cost of its steps
    "two_cores_s": 10.0,     # and under 10 s on two cores
}
FRICTION = {"hub_coulomb": 0.05, "b_hub": 0.01}


def costs(fmu: str, step_size: float, stop_time: float, repeat: int) -> dict:
    linear = arm_plant_options(fmu=fmu, step_size=step_size, stop_time=stop_time, record=[])
    with FmuPlant(options=linear) as plant:
        n = plant.options.n_steps
        u = 0.3 * np.sin(2 * np.pi * np.arange(n + 1) * step_size / stop_time)[:, None]
        linear_trial_s = min(_timed(lambda: plant.run_trial(u)) for _ in range(10 * repeat))
    options = arm_plant_options(fmu=fmu, step_size=step_size, stop_time=stop_time, record=[], parameters=FRICTION)
    with FmuPlant(options=options) as plant:
        trial_s = min(_timed(lambda: plant.run_trial(u)) for _ in range(10 * repeat))
        one = min(_timed(lambda: linearise_along(plant, u, ["tip_angle"], workers=1)) for _ in range(repeat))
        workers = max(2, worker_count())
        shared = min(_timed(lambda: linearise_along(plant, u, ["tip_angle"], workers=workers)) for _ in range(repeat))
        model = linearise_along(plant, u, ["tip_angle"], workers=1)
        dask = dask_costs(plant, u, workers, repeat)
    steps = model.fmu_steps
    fmu_s = trial_s / n * steps
    return {"samples": n, "steps": steps, "scheme": model.scheme, "trial_s": trial_s, "linear_trial_s": linear_trial_s,
            "fmu_steps_s": fmu_s, "one_core_s": one,
            "workers": workers, "shared_s": shared, "vs_fmu_one_core": one / fmu_s, **dask}


def dask_costs(plant, u: np.ndarray, workers: int, repeat: int) -> dict:
    """One linearisation on a local Dask cluster of ``workers - 1`` workers beside this process (s), and the
    cluster's start-up (s); empty without Dask."""
    try:
        from pyilc.cluster import connect
        start = time.perf_counter()
        with connect(workers=workers - 1) as cluster:
            started_s = time.perf_counter() - start
            dask_s = min(_timed(lambda: linearise_along(plant, u, ["tip_angle"], cluster=cluster))
                         for _ in range(repeat))
            steps = linearise_along(plant, u, ["tip_angle"], cluster=cluster).fmu_steps  # each worker's trials too
    except Exception as exc:  # noqa: BLE001 -- a benchmark row that could not run says why
        return {"dask_error": f"{type(exc).__name__}: {exc}"}
    return {"dask_s": dask_s, "dask_start_s": started_s, "dask_steps": steps}


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="build/fmi2/FlexibleArm.fmu")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--tiny", action="store_true", help="a 0.3 s horizon: checks the script, times nothing")
    args = parser.parse_args(argv)
    s = costs(args.fmu, 0.005, 0.3 if args.tiny else 6.0, 1 if args.tiny else args.repeat)
    print(f"| friction arm, N = {s['samples']}, {s['scheme']} differences | FMU steps | wall / s |\n| --- | --- | --- |\n"
          f"| the FMU's own cost (a trial's {s['trial_s'] * 1e3:.1f} ms per {s['samples']} steps) | {s['steps']} | "
          f"{s['fmu_steps_s']:.2f} |\n| one linearisation, one core | {s['steps']} | {s['one_core_s']:.2f} |\n"
          f"| one linearisation, {s['workers']} processes | {s['steps']} | {s['shared_s']:.2f} |")
    if "dask_s" in s:
        print(f"| one linearisation, this process and {s['workers'] - 1} Dask worker(s) (the cluster's start-up, "
              f"{s['dask_start_s']:.1f} s, apart) | {s['dask_steps']} | {s['dask_s']:.2f} |")
    else:
        print(f"| on Dask: not measured ({s['dask_error']}) | | |")
    print(f"a trial of the friction arm: {s['trial_s'] * 1e3:.2f} ms, {s['trial_s'] / s['linear_trial_s']:.1f}x the "
          f"linear arm's {s['linear_trial_s'] * 1e3:.2f} ms")
    print(f"one core against the FMU's own cost: {s['vs_fmu_one_core']:.2f}x (target {TARGETS['vs_fmu_one_core']}x: "
          f"{'met' if s['vs_fmu_one_core'] <= TARGETS['vs_fmu_one_core'] else 'NOT met'})")
    print(f"{s['workers']} processes: {s['shared_s']:.2f} s (target {TARGETS['two_cores_s']} s on two cores: "
          f"{'met' if s['shared_s'] <= TARGETS['two_cores_s'] else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
