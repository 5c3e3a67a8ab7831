"""Benchmarks: what users wait for, as ratios measured in one run.

    python -m benchmarks.run [--tiny] [--out benchmarks]

writes ``results.md`` (also printed) and ``results.json``. ``--tiny`` runs
every benchmark on a very small case (the test suite uses it to check that
the scripts work; its timings mean nothing).
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from fmu_build.builder import build_all  # noqa: E402
from fmu_build.compiler import fmi_headers_dir, find_compiler  # noqa: E402
from fmu_build.flexible_arm import FLEXIBLE_ARM  # noqa: E402
from pyilc.experiment.config import RunConfig, validate  # noqa: E402
from pyilc.experiment.setup import Experiment  # noqa: E402
from pyilc.feedback import LinearPD, PDFeedback  # noqa: E402
from pyilc.plant import FmuPlant  # noqa: E402
from pyilc.experiment.arm import arm_plant_options  # noqa: E402
from pyilc.run.rundir import RunFolder  # noqa: E402
from pyilc.run.runner import IlcRun  # noqa: E402

from .startup import markdown as startup_markdown, startup_costs, startup_targets  # noqa: E402

TARGETS = {
    "compiled_vs_c": 2.0,         # compiled loop with the PD feedback within 2x of a C master with it (goal 1.3x)
    "compiled_run_speedup": 5.0,  # the default 30-trial run at least 5x faster in process than with the Python loop
    "pyilc_vs_raw": 1.3,          # pyilc per-step cost within 1.3x of the raw ctypes floor
    "pythonfmu_vs_pyilc": 5.0,    # at least 5x faster than the pythonfmu arm
    "reinstantiate_vs_state": 100.0,  # state restore at least 100x faster than re-instantiation
    "default_run_s": 5.0,         # 30-trial default run under 5 s
}


def best_of(fn, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls, s (the least disturbed one)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def c_step_costs(fmus: dict[int, Path], steps: int, modes: list[int], work: Path) -> dict:
    driver = work / "step_driver"
    subprocess.run([find_compiler(), "-O2", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers_dir()}",
                    "-o", str(driver), str(Path(__file__).parent / "step_driver.c"), "-ldl", "-lm"], check=True)
    out = {}
    for version, fmu in fmus.items():
        unzip = work / f"c{version}"
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        library = next((unzip / "binaries").rglob("FlexibleArm.so"))
        for n in modes:
            line = subprocess.run([str(driver), str(version), str(library), md.guid, str(vr["tau"]), str(vr["tip_angle"]),
                                   str(vr["n_modes"]), str(n), str(steps)],
                                  capture_output=True, text=True, check=True).stdout.split()
            out[f"fmi{version}_modes{n}"] = float(line[0])
        line = subprocess.run([str(driver), str(version), str(library), md.guid, str(vr["tau"]), str(vr["tip_angle"]),
                               str(vr["n_modes"]), "3", str(steps), "1"],
                              capture_output=True, text=True, check=True).stdout.split()
        out[f"fmi{version}_modes3_with_feedback"] = float(line[0])
    return out


def raw_ctypes_loop(plant: FmuPlant, u: np.ndarray) -> None:
    """The floor: the same FMI calls as pyilc's loop on preallocated arrays, nothing else."""
    plant.rewind()
    layout = plant._layout
    comp, set_, get, step = layout.component, layout.set_real, layout.get_real, layout.do_step
    vr_in, val_in, vr_out, val_out = layout.vr_in, layout.val_in, layout.vr_out, layout.val_out
    address = ctypes.addressof(val_out)
    n_out, h = len(plant.recorded), plant.options.step_size
    for k in range(len(u) - 1):
        val_in[0] = u[k]
        set_(comp, vr_in, 1, val_in)
        step(comp, k * h, h, 1)
        get(comp, vr_out, n_out, address)


def initialised_slave(md, unzip: str, name: str) -> FMU2Slave:
    """An FMI 2 slave of the extracted FMU, instantiated and initialised at t = 0."""
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


def plain_fmpy_loop(fmu: Path, u: np.ndarray, h: float, names=("tip_angle", "hub_angle")) -> float:
    """The plainest fmpy loop: FMU2Slave with lists, one trial; returns its time."""
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = initialised_slave(md, unzip, "plain")
    vr_in, vr_out = [vr["tau"]], [vr[n] for n in names]
    start = time.perf_counter()
    for k in range(len(u) - 1):
        slave.setReal(vr_in, [float(u[k])])
        slave.doStep(k * h, h)
        slave.getReal(vr_out)
    elapsed = time.perf_counter() - start
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return elapsed


def build_python_fmu(work: Path) -> Path:
    env = {"PYTHONPATH": str(ROOT / "tests"), "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin"}
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(Path(__file__).parent / "python_arm.py"),
                    "--dest", str(work), str(ROOT / "tests" / "beam_reference.py")], check=True, env=env,
                   capture_output=True)
    return work / "FlexibleArmPy.fmu"


def per_step_costs(fmu: Path, python_fmu: Path, stop_time: float, repeat: int) -> dict:
    h = 1e-3
    options = arm_plant_options(step_size=h, stop_time=stop_time)
    n = options.n_steps
    u = np.where(np.arange(n + 1) < 100, 1.0, 0.0)
    result = {}
    python, compiled = (FmuPlant(fmu, dataclasses.replace(options, loop=loop)) for loop in ("python", "compiled"))
    with python, compiled:
        reference = np.sin(np.pi * options.time_grid() / 3)
        fb = PDFeedback(LinearPD(reference, 0, 0.5, 0.02, h))
        loops = {"raw_ctypes": lambda: raw_ctypes_loop(python, u), "pyilc_plant": lambda: python.run_trial(u),
                 "pyilc_plant_with_feedback": lambda: python.run_trial(u, fb),
                 "compiled_plant": lambda: compiled.run_trial(u),
                 "compiled_plant_with_feedback": lambda: compiled.run_trial(u, fb)}
        best = {name: float("inf") for name in loops}
        for _ in range(3 * repeat):  # interleaved, so a noisy moment hits all of them alike
            for name, fn in loops.items():
                best[name] = min(best[name], best_of(fn, 1))
        result.update({name: t / n for name, t in best.items()})
    result["plain_fmpy_loop"] = min(plain_fmpy_loop(fmu, u, h) for _ in range(repeat)) / n
    signal = np.array(list(zip(options.time_grid(), u)), dtype=[("time", float), ("tau", float)])
    result["fmpy_simulate_fmu"] = best_of(lambda: simulate_fmu(str(fmu), stop_time=stop_time, output_interval=h,
                                                               input=signal, output=["tip_angle"]), repeat) / n
    result["pythonfmu_arm"] = min(plain_fmpy_loop(python_fmu, u, h) for _ in range(max(1, repeat // 2))) / n
    return result


def rewind_costs(fmu: Path, repeat: int) -> dict:
    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))

    def fresh():
        return initialised_slave(md, unzip, "rewind")

    slave = fresh()
    state = slave.getFMUstate()

    def reset():
        slave.reset()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()

    def reinstantiate():
        s = fresh()
        s.terminate()
        s.freeInstance()

    def loop(fn, count):
        return lambda: [fn() for _ in range(count)]

    count = max(repeat * 20, 20)
    out = {"state_restore": best_of(loop(lambda: slave.setFMUstate(state), count), 3) / count,
           "reset_and_initialise": best_of(loop(reset, count), 3) / count,
           "free_instantiate_initialise": best_of(loop(reinstantiate, max(count // 10, 2)), 3) / max(count // 10, 2)}
    slave.freeFMUstate(state)
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return out


def default_run(fmu: Path, work: Path, trials: int, stop_time: float, loop: str = "auto") -> dict:
    """A whole default run in this process with the given trial loop: its
    wall time, the trials' own (rewind plus stepping) and what the rest of
    a trial costs (law, Q filter, cos b, files, plots)."""
    config = RunConfig()
    config.plant.fmu = str(fmu)
    config.plant.stop_time = stop_time
    config.law.lead_samples = min(config.law.lead_samples, int(round(stop_time / config.plant.step_size)) // 2)
    config.trials = trials
    config.plant.loop = loop
    with Experiment(validate(config)) as experiment:
        folder = RunFolder(work / f"run_{loop}")
        folder.check_or_write_config(config)
        parts = {"plant": 0.0, "save": 0.0}

        def save(outcome):
            start = time.perf_counter()
            folder.save_trial(outcome.index, u=outcome.trial.u, y=outcome.y, e_measured=outcome.e_measured)
            parts["save"] += time.perf_counter() - start
            parts["plant"] += outcome.trial.wall_s

        start = time.perf_counter()
        experiment.run(trials, on_trial=save)
        loop_wall = time.perf_counter() - start
    start = time.perf_counter()
    whole = IlcRun(config, work / f"whole_{loop}").run(progress=False)  # the same, files and plots included
    whole_wall = time.perf_counter() - start
    per_trial = [m.wall_s for m in whole.metrics]
    return {"trials": trials, "loop": loop, "wall_s": whole_wall, "trials_wall_s": loop_wall,
            "plant_s": parts["plant"], "saving_s": parts["save"],
            "law_and_rest_s": loop_wall - parts["plant"] - parts["save"],
            "per_trial_mean_s": float(np.mean(per_trial)), "per_trial_min_s": float(np.min(per_trial)),
            "per_trial_max_s": float(np.max(per_trial))}


def accuracy_vs_cost(fmu: Path, step_sizes: list[float], stop_time: float) -> list[dict]:
    """Tip angle error against a tight solve_ivp of the continuous-input model,
    u(t) = 0.5 sin(3 t) sampled and held at each step, and cost per step."""
    from scipy.integrate import solve_ivp

    from beam_reference import TABLE1, ModalReference
    ref = ModalReference(TABLE1, 3)
    sol = solve_ivp(lambda t, x: ref.A @ x + ref.B * 0.5 * np.sin(3 * t), (0, stop_time),
                    np.zeros(ref.A.shape[0]), method="DOP853", rtol=1e-12, atol=1e-15, dense_output=True)
    rows = []
    for h in step_sizes:
        options = arm_plant_options(step_size=h, stop_time=stop_time)
        t = options.time_grid()
        with FmuPlant(fmu, options) as plant:
            trial = plant.run_trial(0.5 * np.sin(3 * t))
            cost = best_of(lambda: plant.run_trial(0.5 * np.sin(3 * t)), 3) / options.n_steps
        exact = ref.outputs(sol.sol(t))["tip_angle"]
        rows.append({"step_size_ms": h * 1e3, "max_abs_error_rad": float(np.abs(trial.output("tip_angle") - exact).max()),
                     "us_per_step": cost * 1e6})
    return rows


FIT_FROM_SAMPLES = 6000
"""The power of N is fitted from this horizon on."""


def horizon_scaling(fmu: Path, step_sizes: list[float], stop_time: float, dense_steps: list[float]) -> dict:
    """Long horizons (``benchmarks.horizon``, a process per point so that the
    peak memory is its own): a 5-trial norm-optimal run (the default solver,
    and the dense one at ``dense_steps``) and ``analyze --trials 5`` per
    step size, and the exponent of a power law fitted to wall time against
    the samples N."""
    def measure(*args) -> dict:
        proc = subprocess.run([sys.executable, "-m", "benchmarks.horizon", *map(str, args)], cwd=ROOT,
                              capture_output=True, text=True, check=True)
        return json.loads(proc.stdout.splitlines()[-1])

    rows = []
    for h in step_sizes:
        row = {"step_size_ms": h * 1e3, "run": measure("run", fmu, h, stop_time),
               "analyze": measure("analyze", fmu, h, stop_time)}
        if h in dense_steps:
            row["run_dense"] = measure("run", fmu, h, stop_time, "--solver", "dense")
        rows.append(row)
    samples = np.array([r["run"]["samples"] for r in rows], dtype=float)
    # the fit leaves out the short horizons, where the fixed costs (start-up, imports) dominate
    large = samples >= FIT_FROM_SAMPLES if np.sum(samples >= FIT_FROM_SAMPLES) >= 3 else np.ones(len(rows), bool)

    def exponent(key: str, stage: str) -> float:
        times = np.array([r[key][stage] for r in rows])
        return float(np.polyfit(np.log(samples[large]), np.log(times[large]), 1)[0])

    return {"stop_time_s": stop_time, "rows": rows, "samples": samples[large].tolist(), "exponent_run": exponent("run", "wall_s"),
            "exponent_run_setup": exponent("run", "setup_s"), "exponent_analyze": exponent("analyze", "wall_s")}


def constrained_costs(fmu: Path, step_sizes: list[float], stop_time: float) -> list[dict]:
    """Constrained norm-optimal ILC (|tau| <= 0.4 N.m, ``benchmarks.horizon
    constrained``, a process per point): the wall time and interior-point
    iterations of each constrained update, and the peak memory."""
    rows = []
    for h in step_sizes:
        proc = subprocess.run([sys.executable, "-m", "benchmarks.horizon", "constrained", str(fmu), str(h),
                               str(stop_time)], cwd=ROOT, capture_output=True, text=True, check=True)
        rows.append({"step_size_ms": h * 1e3, **json.loads(proc.stdout.splitlines()[-1])})
    return rows


def nlogn_exponent(samples: list[float]) -> float:
    """The power k of N that N log N looks like over these N (a fit on log-log axes)."""
    n = np.asarray(samples, dtype=float)
    return float(np.polyfit(np.log(n), np.log(n * np.log(n)), 1)[0])


def markdown(results: dict) -> str:
    lines = ["# Benchmarks", "", f"Measured {results['when']} on {results['machine']}; "
             "timings are ratios within this one run (machines here are noisy).", ""]
    c = results["c_step_ns"]
    lines += ["## 1. Cost of one doStep inside the FMU (C driver, ns)", "",
              "| n_modes | " + " | ".join(str(n) for n in results["modes"]) + " |",
              "| --- | " + " | ".join("---" for _ in results["modes"]) + " |"]
    for v in (2, 3):
        lines.append(f"| FMI {v} | " + " | ".join(f"{c[f'fmi{v}_modes{n}']:.0f}" for n in results["modes"]) + " |")
    lines += ["", "With pyilc's default PD feedback of the tip computed in the same C loop (3 modes): "
              + ", ".join(f"FMI {v} {c[f'fmi{v}_modes3_with_feedback']:.0f} ns" for v in (2, 3))
              + " per step: the floor of the compiled loop."]
    p = results["per_step_us"]
    raw = p["raw_ctypes"]
    lines += ["", f"## 2. Cost per step through Python, one {results['trial_s']:g} s trial at 1 ms", "",
              "| loop | us per step | ratio to the raw ctypes floor |", "| --- | --- | --- |"]
    for name in ("compiled_plant", "compiled_plant_with_feedback", "raw_ctypes", "pyilc_plant",
                 "pyilc_plant_with_feedback", "plain_fmpy_loop", "fmpy_simulate_fmu", "pythonfmu_arm"):
        lines.append(f"| {name} | {p[name] * 1e6:.2f} | {p[name] / raw:.2f} |")
    r = results["rewind_s"]
    lines += ["", "## 3. Rewinding to t = 0 between trials", "", "| method | us | ratio to state restore |",
              "| --- | --- | --- |"]
    for name in ("state_restore", "reset_and_initialise", "free_instantiate_initialise"):
        lines.append(f"| {name} | {r[name] * 1e6:.1f} | {r[name] / r['state_restore']:.0f} |")
    lines += ["", f"## 4. A whole default ILC run ({results['default_run']['trials']} trials, in this process)", "",
              "| trial loop | whole run (files, plots) / s | the trials / s | in the plant / s | saving trials / s | "
              "law, Q filter, cos b, rest / s | per trial (history.csv wall_s) mean / ms |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for d in (results["default_run_python"], results["default_run"]):
        lines.append(f"| {d['loop']} | {d['wall_s']:.2f} | {d['trials_wall_s']:.3f} | {d['plant_s']:.3f} | "
                     f"{d['saving_s']:.3f} | {d['law_and_rest_s']:.3f} | {d['per_trial_mean_s'] * 1e3:.2f} |")
    lines += ["",
              "## 5. Accuracy vs cost (input 0.5 sin(3t) sampled and held; error against solve_ivp, rtol 1e-12)", "",
              "| step / ms | max tip error / rad | us per step |", "| --- | --- | --- |"]
    for row in results["accuracy"]:
        lines.append(f"| {row['step_size_ms']:g} | {row['max_abs_error_rad']:.3g} | {row['us_per_step']:.2f} |")
    lines += ["", "The FMU's step is exact for an input held over the step; the error here is the input's "
              "sample-and-hold, O(h)."]
    z = results["horizon"]
    lines += ["", f"## 6. Long horizons ({z['stop_time_s']:g} s trials; each point a process of its own)", "",
              "5-trial norm-optimal run (solver `auto`, in memory: identification, set-up, trials) and "
              "`analyze --trials 5` of the default law (its lead kept in seconds):", "",
              "| step / ms | N + 1 | run: solver | identify / s | set-up / s | 5 trials / s | peak / MB | final RMS / rad "
              "| analyze / s | analyze peak / MB | dense solver: set-up / s, peak / MB |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in z["rows"]:
        r, a = row["run"], row["analyze"]
        dense = row.get("run_dense")
        dense_text = f"{dense['setup_s']:.2f}, {dense['peak_mb']:.0f}" if dense else "(not run)"
        lines.append(f"| {row['step_size_ms']:g} | {r['samples']} | {r['solver']} | {r['identify_s']:.2f} | "
                     f"{r['setup_s']:.2f} | {r['trials_s']:.2f} | {r['peak_mb']:.0f} | {r['final_rms_rad']:.3g} | "
                     f"{a['wall_s']:.2f} | {a['peak_mb']:.0f} | {dense_text} |")
    lines += ["", f"Fitted power of N (wall time ~ N^k, for N + 1 from {min(z['samples']):.0f} on): the run k = {z['exponent_run']:.2f} (its set-up "
              f"{z['exponent_run_setup']:.2f}), analyze k = {z['exponent_analyze']:.2f}; N log N over this range "
              f"is k = {nlogn_exponent(z['samples']):.2f}.",
              "", f"## 7. Constrained norm-optimal ILC (|tau| <= 0.4 N.m, {stop_time_of(results)} s trials)", "",
              "Each update a QP (sparse, on the realisation; Clarabel), 3 trials, a process per point:", "",
              "| step / ms | N + 1 | QP | update / s | iterations | RMS per trial / rad | peak / MB |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in results["constrained"]:
        lines.append(f"| {row['step_size_ms']:g} | {row['samples']} | {row['qp']} | "
                     f"{', '.join(f'{x:.2f}' for x in row['update_s'])} | {', '.join(map(str, row['iterations']))} | "
                     f"{', '.join(f'{x:.4g}' for x in row['rms_rad'])} | {row['peak_mb']:.0f} |")
    if "startup" in results:
        lines += startup_markdown(results["startup"])
    lines += ["", "## Targets", "", "| target | measured | met |", "| --- | --- | --- |"]
    for row in results["targets"]:
        lines.append(f"| {row['target']} | {row['measured']} | {'yes' if row['met'] else 'no: ' + row['why']} |")
    return "\n".join(lines) + "\n"


def targets(results: dict) -> list[dict]:
    p, r, d = results["per_step_us"], results["rewind_s"], results["default_run"]
    c = results["c_step_ns"]
    rows = []
    floor = min(c["fmi2_modes3_with_feedback"], c["fmi3_modes3_with_feedback"]) * 1e-9  # the faster C master
    ratio = p["compiled_plant_with_feedback"] / floor
    rows.append({"target": "compiled loop with the PD feedback within 2x of a C master with it (goal 1.3x)",
                 "measured": f"{ratio:.2f}x", "met": ratio <= TARGETS["compiled_vs_c"],
                 "why": f"{ratio:.2f}x: the trial's set-up (arrays, rewind) is counted per step too"})
    python_run = results["default_run_python"]
    speedup = python_run["trials_wall_s"] / d["trials_wall_s"]
    rows.append({"target": "default 30-trial run at least 5x faster in process than with the Python loop (the trials)",
                 "measured": f"{speedup:.1f}x ({python_run['trials_wall_s']:.2f} s -> {d['trials_wall_s']:.2f} s)",
                 "met": speedup >= TARGETS["compiled_run_speedup"],
                 "why": f"{speedup:.1f}x: the law's update, the Q filter and saving each trial remain"})
    whole = python_run["wall_s"] / d["wall_s"]
    rows.append({"target": "the whole default run with its files and plots at least 5x faster",
                 "measured": f"{whole:.1f}x ({python_run['wall_s']:.2f} s -> {d['wall_s']:.2f} s)",
                 "met": whole >= TARGETS["compiled_run_speedup"],
                 "why": f"{whole:.1f}x: once the trials take {d['trials_wall_s']:.2f} s, the end of the run "
                        f"(the two plots with matplotlib, summary.json) takes most of the "
                        f"{d['wall_s']:.2f} s"})
    ratio = p["pyilc_plant"] / p["raw_ctypes"]
    rows.append({"target": "pyilc per step within 1.3x of raw ctypes", "measured": f"{ratio:.2f}x",
                 "met": ratio <= TARGETS["pyilc_vs_raw"],
                 "why": f"{(ratio / TARGETS['pyilc_vs_raw'] - 1) * 100:.0f}% over: the loop also stores outputs and inputs"})
    speed = p["pythonfmu_arm"] / p["compiled_plant"]
    python_part = (p["pythonfmu_arm"] - p["plain_fmpy_loop"]) * 1e6
    rows.append({"target": "at least 5x faster than the pythonfmu arm (pyilc's default, compiled loop)",
                 "measured": f"{speed:.1f}x (the Python loop: {p['pythonfmu_arm'] / p['pyilc_plant']:.1f}x)",
                 "met": speed >= TARGETS["pythonfmu_vs_pyilc"],
                 "why": f"{speed:.1f}x, {(1 - speed / TARGETS['pythonfmu_vs_pyilc']) * 100:.0f}% short: the Python arm "
                        f"costs only {python_part:.1f} us per step more than fmpy's own call path (a numpy mat-vec of "
                        "8 states), so fmpy's per-call overhead, which both share, dominates"})
    rewind = r["free_instantiate_initialise"] / r["state_restore"]
    rows.append({"target": "state restore 100x faster than re-instantiation", "measured": f"{rewind:.0f}x",
                 "met": rewind >= TARGETS["reinstantiate_vs_state"], "why": f"only {rewind:.0f}x"})
    rows += horizon_targets(results["horizon"])
    rows += constrained_targets(results["constrained"])
    if "startup" in results:
        rows += startup_targets(results["startup"])
    rows.append({"target": "30-trial default run under 5 s", "measured": f"{d['wall_s']:.2f} s",
                 "met": d["trials"] == 30 and d["wall_s"] < TARGETS["default_run_s"],
                 "why": "not a 30-trial run (tiny mode)" if d["trials"] != 30 else f"{d['wall_s'] - 5:.2f} s over"})
    return rows


DENSE_ANALYZE_1MS_S = 56.3
"""``pyilc analyze`` of the default experiment at 1 ms with the dense trial
map (before the matrix-free analysis), measured on this machine type on
2026-12-15 (the issue that asked for it measured 58-80 s)."""


def stop_time_of(results: dict) -> float:
    return results["constrained_stop_time_s"]


def constrained_targets(rows: list[dict]) -> list[dict]:
    one = next((row for row in rows if round(row["step_size_ms"], 6) == 1.0), None)
    if one is None:
        return [{"target": "1 ms: one constrained norm-optimal update within 2 s and 1 GB",
                 "measured": "not run (tiny mode)", "met": False, "why": "tiny mode"}]
    slowest = max(one["update_s"])
    return [{"target": "1 ms (N = 6001): one constrained norm-optimal update within 2 s and 1 GB",
             "measured": f"{slowest:.2f} s (slowest of {len(one['update_s'])}), {one['peak_mb']:.0f} MB",
             "met": slowest <= 2.0 and one["peak_mb"] <= 1024, "why": "over a limit"}]


def horizon_targets(z: dict) -> list[dict]:
    by_step = {round(row["step_size_ms"], 6): row for row in z["rows"]}
    rows = []
    fine = by_step.get(0.1)
    if fine is None:
        return [{"target": "long horizons at 0.1 ms", "measured": "not run (tiny mode)", "met": False,
                 "why": "tiny mode"}]
    r, a = fine["run"], fine["analyze"]
    rows.append({"target": "0.1 ms (N = 60,000): 5-trial norm-optimal run within 2 GB and a few minutes, "
                           "to 5e-3 rad RMS or better",
                 "measured": f"{r['wall_s']:.1f} s, {r['peak_mb']:.0f} MB, {r['final_rms_rad']:.3g} rad",
                 "met": r["peak_mb"] <= 2048 and r["wall_s"] <= 300 and r["final_rms_rad"] <= 5e-3,
                 "why": "over a limit"})
    rows.append({"target": "0.1 ms: analyze --trials 5 within 4 GB",
                 "measured": f"{a['wall_s']:.1f} s, {a['peak_mb']:.0f} MB", "met": a["peak_mb"] <= 4096,
                 "why": "over 4 GB"})
    one = by_step[1.0]
    speedup = DENSE_ANALYZE_1MS_S / one["analyze"]["wall_s"]
    rows.append({"target": f"1 ms: analyze at least 10x faster than with the dense map ({DENSE_ANALYZE_1MS_S:g} s "
                           "measured before)",
                 "measured": f"{speedup:.1f}x ({one['analyze']['wall_s']:.2f} s)", "met": speedup >= 10,
                 "why": f"only {speedup:.1f}x"})
    setup = one["run_dense"]["setup_s"] / one["run"]["setup_s"]
    rows.append({"target": "1 ms: norm-optimal set-up at least 10x faster than the dense solver's (this run)",
                 "measured": f"{setup:.1f}x ({one['run_dense']['setup_s']:.2f} s -> {one['run']['setup_s']:.2f} s)",
                 "met": setup >= 10, "why": f"only {setup:.1f}x"})
    reference = nlogn_exponent(z["samples"])
    for name, key in (("norm-optimal run", "exponent_run"), ("analyze", "exponent_analyze")):
        rows.append({"target": f"{name}: cost growth close to N log N (k = {reference:.2f} here)",
                     "measured": f"k = {z[key]:.2f}", "met": z[key] <= reference + 0.15,
                     "why": f"k = {z[key]:.2f}"})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny", action="store_true", help="a very small case of every benchmark (for tests)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent, help="folder for results.md and results.json")
    args = parser.parse_args(argv)
    tiny = args.tiny
    with tempfile.TemporaryDirectory(prefix="bench_") as tmp:
        work = Path(tmp)
        built = build_all(FLEXIBLE_ARM, work / "fmus")
        fmus = {b.fmi_version: b.path for b in built}
        python_fmu = build_python_fmu(work / "pyfmu")
        modes = [1, 3] if tiny else list(range(1, 9))
        trial_s = 0.2 if tiny else 6.0
        results = {
            "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}",
            "tiny": tiny, "modes": modes, "trial_s": trial_s,
            "c_step_ns": c_step_costs(fmus, 2000 if tiny else 200_000, modes, work),
            "per_step_us": per_step_costs(fmus[2], python_fmu, trial_s, 1 if tiny else 5),
            "rewind_s": rewind_costs(fmus[2], 1 if tiny else 20),
            "default_run": default_run(fmus[2], work, 2 if tiny else 30, trial_s, "compiled"),
            "default_run_python": default_run(fmus[2], work, 2 if tiny else 30, trial_s, "python"),
            "accuracy": accuracy_vs_cost(fmus[2], [1e-3, 1e-2] if tiny else [1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2],
                                         0.5 if tiny else 6.0),
            "horizon": horizon_scaling(fmus[2], [4e-3, 2e-3] if tiny else [4e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4],
                                       1.0 if tiny else 6.0, [4e-3] if tiny else [4e-3, 2e-3, 1e-3]),
            "constrained_stop_time_s": 1.0 if tiny else 6.0,
            "constrained": constrained_costs(fmus[2], [4e-3] if tiny else [5e-3, 1e-3], 1.0 if tiny else 6.0),
            "startup": startup_costs(fmus[2], work / "startup", 1 if tiny else 7),
        }
        results["targets"] = targets(results)
    args.out.mkdir(parents=True, exist_ok=True)
    text = markdown(results)
    (args.out / "results.md").write_text(text)
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
