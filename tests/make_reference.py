"""Regenerate the reference outputs (fmi-cross-check layout) under
tests/reference/. Run only on purpose: ``make reference``. The checked-in
files are what test_reference.py compares every build against."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent))

from fmu_build import __version__  # noqa: E402
from fmu_build.builder import binary_folder, build_fmu  # noqa: E402
from fmu_build.flexible_arm import FLEXIBLE_ARM  # noqa: E402

MODEL = "FlexibleArm"
OUTPUTS = ("tip_angle", "hub_angle", "hub_speed", "tip_deflection")
OPTIONS = {"StartTime": 0.0, "StopTime": 3.0, "StepSize": 0.001, "RelTol": 1e-6}


def reference_dir(fmi_version: int) -> Path:
    """``reference/fmus/<2.0|3.0>/cs/<platform>/fmu_build/<version>/FlexibleArm``."""
    return (HERE / "reference" / "fmus" / f"{fmi_version}.0" / "cs" / binary_folder(fmi_version)
            / "fmu_build" / __version__ / MODEL)


def input_table() -> tuple[list[str], np.ndarray]:
    """A torque pulse, a reversal and a chirp, piecewise constant on 10 ms blocks."""
    t = np.round(np.arange(0, 301) * 0.01, 12)
    tau = np.where(t < 0.1, 0.0, np.where(t < 0.4, 1.0, np.where(t < 0.6, -1.2, 0.4 * np.sin(2 * np.pi * t * t))))
    rows = []
    for k in range(len(t)):
        if k > 0:
            rows.append((t[k], tau[k - 1], 0.0))  # hold, then jump at the same time
        rows.append((t[k], tau[k], 0.0))
    return ["time", "tau", "tau_dist"], np.array(rows)


def write_csv(path: Path, names: list[str], data: np.ndarray) -> None:
    lines = [",".join(f'"{n}"' for n in names)]
    lines += [",".join(repr(float(x)) for x in row) for row in data]
    path.write_text("\n".join(lines) + "\n")


def simulate(fmu: Path, directory: Path):
    from fmpy import read_csv, simulate_fmu
    opts = read_options(directory)
    return simulate_fmu(str(fmu), start_time=opts["StartTime"], stop_time=opts["StopTime"],
                        output_interval=opts["StepSize"], input=read_csv(str(directory / f"{MODEL}_in.csv")),
                        output=list(OUTPUTS))


def read_options(directory: Path) -> dict[str, float]:
    pairs = (line.split(",") for line in (directory / f"{MODEL}_ref.opt").read_text().splitlines() if line)
    return {k: float(v) for k, v in pairs}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for version in (2, 3):
            directory = reference_dir(version)
            directory.mkdir(parents=True, exist_ok=True)
            names, data = input_table()
            write_csv(directory / f"{MODEL}_in.csv", names, data)
            (directory / f"{MODEL}_ref.opt").write_text("".join(f"{k},{v}\n" for k, v in OPTIONS.items()))
            fmu = build_fmu(FLEXIBLE_ARM, version, Path(tmp) / f"{version}.fmu").path
            result = simulate(fmu, directory)
            write_csv(directory / f"{MODEL}_ref.csv", list(result.dtype.names),
                      np.column_stack([result[n] for n in result.dtype.names]))
            print(f"wrote {directory}")


if __name__ == "__main__":
    main()
