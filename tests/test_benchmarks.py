"""The benchmark scripts run (on a tiny case: its timings mean nothing)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def test_benchmarks_run_on_a_tiny_case(tmp_path):
    root = Path(__file__).parent.parent
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", "--tiny", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["c_step_ns"]) == {"fmi2_modes1", "fmi2_modes3", "fmi3_modes1", "fmi3_modes3",
                                         "fmi2_modes3_with_feedback", "fmi3_modes3_with_feedback"}
    assert all(v > 0 for v in results["c_step_ns"].values())
    assert {"raw_ctypes", "pyilc_plant", "plain_fmpy_loop", "fmpy_simulate_fmu", "pythonfmu_arm", "compiled_plant",
            "compiled_plant_with_feedback"} <= set(results["per_step_us"])
    assert results["default_run"]["loop"] == "compiled" and results["default_run_python"]["loop"] == "python"
    assert results["rewind_s"]["state_restore"] > 0 and len(results["accuracy"]) == 2
    # the accuracy rows are physics, not timing: sample-and-hold error grows with the step
    assert results["accuracy"][0]["max_abs_error_rad"] < results["accuracy"][1]["max_abs_error_rad"]
    horizon = results["horizon"]
    assert [row["run"]["samples"] for row in horizon["rows"]] == [251, 501]  # 1 s at 4 and 2 ms
    assert horizon["rows"][0]["run_dense"]["solver"] == "dense" and horizon["rows"][1]["run"]["solver"] == "riccati"
    assert all(row["analyze"]["peak_mb"] > 0 for row in horizon["rows"])
    constrained = results["constrained"][0]
    assert constrained["samples"] == 251 and constrained["qp"] == "sparse, on the realisation"
    assert len(constrained["update_s"]) == 2 and all(i > 0 for i in constrained["iterations"])
    assert "## Targets" in (tmp_path / "results.md").read_text()
    startup = results["startup"]
    assert startup["repeat"] == 1 and 0 < startup["trials_s"] < startup["run_no_plots_s"]
    assert {"help_ratio", "run_ratio", "run_no_plots_ratio"} <= set(startup)
    assert 0 < startup["minimal_figures_s"] and 0 < startup["figures_s"]
    assert "two figures with one axes" in (tmp_path / "results.md").read_text()
    assert "## 8. Start-up of the command line" in (tmp_path / "results.md").read_text()


def test_the_linearisation_benchmark_runs_on_a_tiny_case(fmus):
    root = Path(__file__).parent.parent
    proc = subprocess.run([sys.executable, "-m", "benchmarks.linearisation", "--tiny", "--fmu", str(fmus[2])],
                          capture_output=True, text=True, cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # central differences: 2 x N (N + 3) / 2 steps (each the trial and its changed trials, N = 60), and the 3 trials
    # that chose the change
    assert "one core against the FMU's own cost" in proc.stdout and "central differences" in proc.stdout
    assert f"| one linearisation, one core | {2 * 60 * 63 // 2 + 3 * 60} |" in proc.stdout
