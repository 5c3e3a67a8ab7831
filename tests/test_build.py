"""The builder's products: valid, reproducible, rebuildable FMUs that run
from fmpy's command line."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv
from fmpy.validation import validate_fmu

from fmu_build.builder import build_fmu
from fmu_build.flexible_arm import FLEXIBLE_ARM
from fmu_driver import OUTPUTS, Driver, torque_pulse



def fmpy_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from fmpy.cli import main; main()", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_fmpy_validate_finds_no_problems(fmu):
    assert validate_fmu(str(fmu)) == []
    proc = fmpy_cli("validate", str(fmu))
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


def test_layout_binaries_sources_documentation(fmu):
    version = 2 if fmu.parent.name == "fmi2" else 3
    folder = "linux64" if version == 2 else "x86_64-linux"
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    assert f"binaries/{folder}/FlexibleArm.so" in names
    assert "documentation/index.html" in names and "modelDescription.xml" in names
    for src in ("engine.c", "arm.c", "linalg.c", "variables.c", "variables.h", f"fmi{version}_adapter.c"):
        assert f"sources/{src}" in names, src
    assert ("sources/buildDescription.xml" in names) == (version == 3)


def test_same_input_gives_byte_identical_fmu(fmus, tmp_path):
    for version, path in fmus.items():
        again = build_fmu(FLEXIBLE_ARM, version, tmp_path / f"again{version}.fmu").path
        assert again.read_bytes() == path.read_bytes(), f"FMI {version}"


def test_fmpy_compile_rebuild_gives_identical_results(fmu, tmp_path):
    rebuilt = tmp_path / "FlexibleArm.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item.filename))
    proc = fmpy_cli("compile", "--all-warnings", "--warning-as-error", str(rebuilt))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with zipfile.ZipFile(rebuilt) as zf:
        assert any(n.endswith("FlexibleArm.so") for n in zf.namelist())

    times = np.round(np.arange(0, 2001) * 1e-3, 12)
    torque = torque_pulse(times, 0.1, 0.3, 1.5)
    with Driver(fmu) as a, Driver(rebuilt) as b:
        ra = a.simulate(times, torque, n_modes=6)
        rb = b.simulate(times, torque, n_modes=6)
    for name in OUTPUTS:
        np.testing.assert_array_equal(ra[name], rb[name], err_msg=name)


def test_fmpy_simulate_command_line_with_input_file(fmu, tmp_path):
    inputs = tmp_path / "in.csv"
    inputs.write_text('"time","tau"\n0,0\n0.1,0\n0.1,1\n0.3,1\n0.3,0\n2,0\n')
    out = tmp_path / "out.csv"
    proc = fmpy_cli("simulate", str(fmu), "--input-file", str(inputs), "--stop-time", "2",
                    "--output-interval", "0.001", "--output-file", str(out),
                    "--output-variables", "tip_angle", "hub_angle")
    assert proc.returncode == 0, proc.stderr
    result = read_csv(str(out))
    assert result["time"][-1] == pytest.approx(2.0)
    # after a positive torque pulse the arm has turned and keeps coasting
    assert result["hub_angle"][-1] > 0.5 and np.all(np.isfinite(result["tip_angle"]))


def test_builder_command_line(tmp_path):
    help_text = subprocess.run([sys.executable, "-m", "fmu_build", "--help"], capture_output=True, text=True)
    assert help_text.returncode == 0
    for option in ("--out", "--fmi-version", "--n-modes"):
        assert option in help_text.stdout
    proc = subprocess.run([sys.executable, "-m", "fmu_build", "--out", str(tmp_path), "--fmi-version", "3",
                           "--n-modes", "5"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "fmi3" / "FlexibleArm.fmu").exists() and not (tmp_path / "fmi2").exists()
    with Driver(tmp_path / "fmi3" / "FlexibleArm.fmu") as d:
        assert next(v for v in d.md.modelVariables if v.name == "n_modes").start == "5"
    bad = subprocess.run([sys.executable, "-m", "fmu_build", "--out", str(tmp_path), "--n-modes", "12"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "n_modes" in bad.stderr and "12" in bad.stderr


def test_demo_script_writes_csv_and_plot(fmus, tmp_path):
    script = Path(__file__).parent.parent / "examples" / "torque_pulse.py"
    proc = subprocess.run([sys.executable, str(script), "--fmu", str(fmus[2]), "--out", str(tmp_path),
                           "--stop-time", "1"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = np.genfromtxt(tmp_path / "torque_pulse.csv", delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(1.0) and data["hub_angle"][-1] > 0
    assert (tmp_path / "torque_pulse.png").stat().st_size > 10_000
