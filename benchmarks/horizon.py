"""One long-horizon measurement in a process of its own, so that its peak
memory is its own:

    python -m benchmarks.horizon run|analyze|constrained FMU STEP_S STOP_S [--solver auto|dense]

prints one JSON line: the wall time of each stage (s) and the process's
peak resident memory (MB). ``run``: a 5-trial norm-optimal run in memory
(identification, the law's set-up, the trials); ``analyze``: ``pyilc
analyze --trials 5`` of the default law with its lead kept in seconds;
``constrained``: norm-optimal ILC with |tau| <= 0.4 N.m, 3 trials, the
wall time of each constrained update (the QP) and its iterations.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time

from pyilc.analysis.analyze import analyze
from pyilc.experiment.config import RunConfig, for_law, validate
from pyilc.experiment.setup import Experiment, build_law
from pyilc.model.lifted import identify
from pyilc.analysis.sensitivity import at_step_size

TRIALS = 5


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def norm_optimal_run(fmu: str, step: float, stop: float, solver: str) -> dict:
    config = for_law({"trials": TRIALS, "plant": {"fmu": fmu, "step_size": step, "stop_time": stop},
                      "law": {"norm_optimal_solver": solver}}, "norm-optimal")
    rms = []
    with Experiment(config) as experiment:
        start = time.perf_counter()
        lifted = identify(experiment.plant)
        identified = time.perf_counter()
        law = experiment.law = build_law(config, experiment.plant, lifted=lifted)
        set_up = time.perf_counter()
        experiment.run(TRIALS, on_trial=lambda outcome: rms.append(outcome.size.rms_error))
        done = time.perf_counter()
    return {"samples": lifted.n, "solver": law.solver_used, "identify_s": identified - start,
            "setup_s": set_up - identified, "trials_s": done - set_up, "wall_s": done - start,
            "final_rms_rad": rms[-1], "peak_mb": peak_mb()}


def constrained_run(fmu: str, step: float, stop: float) -> dict:
    config = for_law({"trials": 3, "plant": {"fmu": fmu, "step_size": step, "stop_time": stop,
                                             "input_min": -0.4, "input_max": 0.4}}, "norm-optimal")
    updates, iterations, rms = [], [], []
    with Experiment(config) as experiment:
        law = experiment.law
        solve = law.constrained_change

        def timed(error, u):
            start = time.perf_counter()
            du = solve(error, u)
            updates.append(time.perf_counter() - start)
            iterations.append(law._constrained.iterations)
            return du

        law.constrained_change = timed
        experiment.run(config.trials, on_trial=lambda outcome: rms.append(outcome.size.rms_error))
    return {"samples": law.samples + 1, "qp": law.details()["constrained"]["qp"], "update_s": updates,
            "iterations": iterations, "rms_rad": rms, "peak_mb": peak_mb()}


def analysis(fmu: str, step: float, stop: float) -> dict:
    base = RunConfig()
    base.plant.fmu, base.plant.stop_time = fmu, stop
    config = at_step_size(validate(base), step)
    start = time.perf_counter()
    report = analyze(config, trials=TRIALS)
    return {"samples": report.samples, "wall_s": time.perf_counter() - start,
            "predicted_final_rms_rad": float(report.predicted.rms_error[-1]), "peak_mb": peak_mb()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("run", "analyze", "constrained"))
    parser.add_argument("fmu")
    parser.add_argument("step", type=float)
    parser.add_argument("stop", type=float)
    parser.add_argument("--solver", default="auto")
    args = parser.parse_args(argv)
    if args.kind == "run":
        result = norm_optimal_run(args.fmu, args.step, args.stop, args.solver)
    elif args.kind == "constrained":
        result = constrained_run(args.fmu, args.step, args.stop)
    else:
        result = analysis(args.fmu, args.step, args.stop)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
