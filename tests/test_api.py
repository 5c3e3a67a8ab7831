"""The public Python API: what ``import pyilc`` gives is documented, and the
README's Python example (examples/any_fmu.py) runs on a third-party FMU."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import pyilc

ROOT = Path(__file__).parent.parent


def test_every_public_name_exists_and_is_documented():
    for name in pyilc.__all__:
        obj = getattr(pyilc, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__doc__ and obj.__doc__.strip(), f"pyilc.{name} has no docstring"
    assert "IlcRun" in pyilc.__all__ and "run_trials" in pyilc.__all__ and "FmuPlant" in pyilc.__all__


def test_the_any_fmu_example_learns_on_a_pythonfmu_plant(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "any_fmu.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("configured: RMS") and "piece by piece (pd)" in lines[1]
    first, final = (float(x) for x in lines[0].split("RMS ")[1].split(" m in")[0].split(" -> "))
    assert first / final >= 10
    assert (tmp_path / "run" / "history.csv").is_file() and (tmp_path / "any_fmu.png").stat().st_size > 10_000
    assert (tmp_path / "convergence.png").stat().st_size > 10_000  # RunHistory.plot()
