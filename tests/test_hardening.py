"""Hardening: valgrind memcheck on a C driver that cycles the FMU's whole
life many times, flat memory over 10,000 reset and instantiate/free cycles,
and two threads each stepping its own instance."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from fmu_build.compiler import fmi_headers_dir, find_compiler
from pyilc.feedback import LinearPD, PDFeedback
from pyilc.plant import FmuPlant
from pyilc.experiment.arm import arm_plant_options

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def lifecycle_driver(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("driver") / "lifecycle_driver"
    subprocess.run([find_compiler(), "-O1", "-g", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers_dir()}",
                    "-o", str(out), str(HERE / "c" / "lifecycle_driver.c"), "-ldl"], check=True)
    return out


def test_valgrind_memcheck_finds_no_leak_and_no_invalid_access(fmu, lifecycle_driver, tmp_path):
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is missing: apt-get install valgrind (.ci/run installs it)")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
    library = next((tmp_path / "binaries").rglob("FlexibleArm.so"))
    version = "2" if md.fmiVersion == "2.0" else "3"
    proc = subprocess.run(["valgrind", "-q", "--leak-check=full", "--show-leak-kinds=definite,indirect,possible",
                           "--errors-for-leak-kinds=definite,indirect,possible", "--error-exitcode=9",
                           str(lifecycle_driver), version, str(library), md.guid, str(vr["tau"]), str(vr["n_modes"]),
                           "20"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stdout + proc.stderr


CYCLES = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from fmu_driver import Driver

    def rss_kb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4

    d = Driver({fmu!r})
    kind = {kind!r}
    slave = d.instance()

    def cycle():
        global slave
        if kind == "reset":
            slave.reset()
        else:
            slave.freeInstance()
            slave = d.instance()
        d.initialize(slave)
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)

    for _ in range(500):
        cycle()
    before = rss_kb()
    for _ in range(10_000):
        cycle()
    print(rss_kb() - before)
""")


@pytest.mark.parametrize("kind", ["reset", "instantiate"])
def test_ten_thousand_cycles_keep_memory_flat(fmus, kind):
    code = CYCLES.format(tests=str(HERE), fmu=str(fmus[2]), kind=kind)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    growth_kb = int(proc.stdout.split()[-1])
    assert growth_kb < 1024, f"resident memory grew by {growth_kb} kB over 10,000 {kind} cycles"


def test_two_threads_each_stepping_its_own_instance_equal_solo_runs(fmu):
    options = [arm_plant_options(stop_time=2.0, parameters={"m_tip": 0.1}), arm_plant_options(stop_time=2.0, parameters={"m_tip": 0.4, "n_modes": 6})]
    inputs = [np.sin(np.arange(2001) * 1e-3 * 4), np.cos(np.arange(2001) * 1e-3 * 3)]
    reference = np.sin(np.pi * np.arange(2001) * 1e-3 / 3)

    def run(i: int, repeats: int) -> list[np.ndarray]:
        with FmuPlant(fmu, options[i]) as plant:
            return [plant.run_trial(inputs[i], PDFeedback(LinearPD(reference, 0, 0.5, 0.02, 1e-3))).outputs.copy()
                    for _ in range(repeats)]

    solo = [run(0, 1)[0], run(1, 1)[0]]
    results: dict[int, list[np.ndarray]] = {}
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(i, 5))) for i in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in (0, 1):
        assert len(results[i]) == 5
        for outputs in results[i]:
            np.testing.assert_array_equal(outputs, solo[i])


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_random_call_sequences_never_crash_and_illegal_calls_are_refused(fmus, version):
    """hypothesis draws sequences of legal and illegal FMI calls and values
    (tests/fmi_fuzz.py holds the model of what is legal); in a subprocess, so
    a crash fails the test instead of killing the session."""
    proc = subprocess.run([sys.executable, str(HERE / "fmi_fuzz.py"), str(fmus[version]), "500"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stdout[-3000:] + proc.stderr[-3000:]
