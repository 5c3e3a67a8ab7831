"""What a new user meets, each ending in one clean line with nothing of
anyone's changed: special files and files far larger than the horizon
needs, the same channel or column twice, command-line numbers that are not
plain decimals, a solver that fails, a fixed input that overflows, and the
extraction folders killed runs leave behind. Each case failed on the code
before these checks (a read that never ends, a silent choice, a traceback,
numpy's warnings)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_fmi3_arrays import array_fmu, data  # noqa: F401  (the session fixture)

from pyilc.errors import ConfigError, IdentificationError
from pyilc.experiment.config import for_law, from_dict
from pyilc.model.lifted import SUPERPOSITION_AMPLITUDE, pulse_scale
from pyilc.plant import extraction
from pyilc.signals import root_mean_square
from pyilc.textfiles import series_byte_limit

PYILC = str(Path(sys.executable).with_name("pyilc"))


def arm(fmus, **sections) -> dict:
    """The arm over 1 s at 5 ms (200 samples): every run here takes well under a second a trial."""
    plant = {"fmu": str(fmus[2]), "stop_time": 1.0, "step_size": 0.005, **sections.pop("plant", {})}
    return {"trials": 3, "plant": plant, **sections}


def pyilc(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([PYILC, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def one_line_error(done: subprocess.CompletedProcess, *fragments: str) -> None:
    assert done.returncode == 2, done
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("pyilc: error: "), done.stderr
    for fragment in fragments:
        assert fragment in done.stderr, done.stderr


# ---- special files and sizes ---------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["law.initial_input_file", "plant.exogenous_file", "reference.file"])
@pytest.mark.parametrize("special", ["/dev/zero", "fifo"])
def test_a_device_or_a_fifo_is_refused_at_once_and_nothing_written(fmus, tmp_path, key, special):
    if special == "fifo":
        os.mkfifo(tmp_path / "fifo")
        special = str(tmp_path / "fifo")
    section, name = key.split(".")
    lines = ["trials = 3", "[plant]", f'fmu = "{fmus[2]}"', "stop_time = 1.0", "step_size = 0.005"]
    if section == "plant":
        lines.append(f'{name} = "{special}"')
    elif section == "reference":
        lines += ["[reference]", 'kind = "csv"', f'file = "{special}"']
    else:
        lines += ["[law]", f'{name} = "{special}"']
    config = tmp_path / "run.toml"
    config.write_text("\n".join(lines) + "\n")
    started = time.monotonic()
    done = pyilc("run", "--config", str(config), "--out", str(tmp_path / "out"), "--no-plots", timeout=30)
    assert time.monotonic() - started < 30
    one_line_error(done, f"{key} {special} is not a regular file")
    assert not (tmp_path / "out").exists()


def test_a_file_far_larger_than_the_horizon_needs_is_refused_before_it_is_read(fmus, tmp_path):
    """A sparse file of 4 GiB (no disk used) behind a valid header: refused by its size at once."""
    big = tmp_path / "big.csv"
    with big.open("wb") as f:
        f.write(b"time,tau\n0,0\n")
        f.truncate(4 * 2 ** 30)
    samples = 201
    assert series_byte_limit(samples, 2) == 16 * 2 ** 20  # the floor: 100 * 201 * 32 * 2 = 1.3 MB is less
    started = time.monotonic()
    with pytest.raises(ConfigError, match=r"law.initial_input_file .*big.csv is 4096.0 MiB, far more than a time "
                                          r"series for the horizon's 201 samples needs \(at most 16.0 MiB"):
        from_dict(arm(fmus, law={"initial_input_file": str(big)}))
    assert time.monotonic() - started < 5
    assert series_byte_limit(10 ** 6, 3) == 100 * 10 ** 6 * 32 * 3  # past the floor it grows with the horizon


# ---- the same channel twice ------------------------------------------------------------------------------------


@pytest.mark.parametrize("plant, message", [
    ({"outputs": ["y", "y[2]"]}, r"plant.outputs = \['y', 'y\[2\]'\] names y\[2\] twice"),
    ({"inputs": ["u", "u[1]"]}, r"plant.inputs = \['u', 'u\[1\]'\] names u\[1\] twice"),
])
def test_an_array_and_its_element_together_are_refused(array_fmu, plant, message):  # noqa: F811
    with pytest.raises(ConfigError, match=message):
        for_law(data(array_fmu, **plant), "ocl-pd")


@pytest.mark.parametrize("key", ["law.initial_input_file", "plant.exogenous_file"])
def test_a_csv_with_a_column_twice_is_refused(fmus, tmp_path, key):
    csv_file = tmp_path / "series.csv"
    name = "tau" if key.startswith("law") else "tau_dist"
    csv_file.write_text(f"time,{name},{name}\n0,0.1,0.2\n1,0.1,0.2\n")
    section, option = key.split(".")
    sections = {section: {option: str(csv_file)}}
    if key.startswith("plant"):
        sections["plant"]["disturbance"] = ""
    with pytest.raises(ConfigError, match=f"has the column {name} more than once"):
        from_dict(arm(fmus, **sections))


@pytest.mark.parametrize("given, fragment", [
    (["--fix", "tau_dist=1", "--fix", "tau_dist=2"], "--fix sets tau_dist more than once"),
    (["--param", "m_tip=0.1", "--param", "m_tip=0.2"], "--param sets m_tip more than once"),
])
def test_a_name_set_twice_on_the_command_line_is_refused(fmus, tmp_path, given, fragment):
    done = pyilc("run", "--fmu", str(fmus[2]), *given, "--out", str(tmp_path / "out"), "--no-plots")
    one_line_error(done, fragment)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["1_0", "\uff11", "inf", "nan", " 1", "0x10"])
def test_only_plain_decimal_numbers_are_taken_on_the_command_line(fmus, tmp_path, value):
    done = pyilc("run", "--fmu", str(fmus[2]), "--fix", f"tau_dist={value}", "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and "is not a plain decimal number" in done.stderr, done
    assert not (tmp_path / "out").exists()


# ---- failures in one line --------------------------------------------------------------------------------------


def test_a_solver_that_fails_stops_the_run_in_one_line_and_keeps_the_finished_trials(fmus, tmp_path):
    """norm_optimal_weight = 1e300 with limits: Clarabel cannot solve the first update; trial 0 stays, with the
    reason in summary.json, and the command ends in one line with exit 2."""
    config = tmp_path / "run.toml"
    config.write_text(f'trials = 4\n[plant]\nfmu = "{fmus[2]}"\nstop_time = 1.0\nstep_size = 0.005\n'
                      'input_min = -0.4\ninput_max = 0.4\n[law]\nname = "norm-optimal"\n'
                      'norm_optimal_weight = 1e300\n')
    done = pyilc("run", "--config", str(config), "--out", str(tmp_path / "out"), "--no-plots")
    one_line_error(done, "stopped: the constrained norm-optimal update was not solved: Clarabel says",
                   "the 1 finished trials are in")
    assert "Traceback" not in done.stderr
    assert len((tmp_path / "out" / "history.csv").read_text().splitlines()) == 2
    import json
    assert "not solved" in json.loads((tmp_path / "out" / "summary.json").read_text())["stopped"]


def test_a_fixed_input_that_overflows_ends_in_the_divergence_stop_alone(fmus, tmp_path):
    config = tmp_path / "run.toml"
    config.write_text(f'trials = 3\n[plant]\nfmu = "{fmus[2]}"\nstop_time = 1.0\nstep_size = 0.005\n'
                      'disturbance = ""\nfixed_inputs = { tau_dist = 1e300 }\n[law]\nlead_samples = 20\n')
    done = pyilc("run", "--config", str(config), "--out", str(tmp_path / "out"), "--no-plots")
    one_line_error(done, "stopped: trial 0: max |e| = ", "exceeds divergence_bound = 100 rad")
    row = (tmp_path / "out" / "history.csv").read_text().splitlines()[1].split(",")
    assert all(np.isfinite(float(x)) for x in row[1:5]), row  # the RMS of errors near 1e300 is not inf


def test_the_rms_of_errors_whose_squares_overflow_is_finite():
    assert root_mean_square(np.array([3.0, 4.0, 0.0, 0.0])) == 2.5
    assert root_mean_square(np.array([[3e300, 0.0], [-4e300, 0.0]])) == pytest.approx(2.5e300, rel=1e-15)
    assert root_mean_square(np.array([1.0, np.inf])) == np.inf


class _Plant:
    """What pulse_scale reads of a plant: the input names and limits."""

    class options:
        inputs = ["tau"]

    input_limits = ((-0.4,), (0.4,))
    input_rate_steps = None


@pytest.mark.parametrize("base, sign, expected", [
    (0.0, 1.0, 0.4 / SUPERPOSITION_AMPLITUDE),     # room 0.4 up: both pulses fit when the unit one is 0.2
    (0.4, 1.0, -0.8 / SUPERPOSITION_AMPLITUDE),    # at the upper limit: downward, room 0.8
    (-0.4, -1.0, 0.8 / SUPERPOSITION_AMPLITUDE),   # at the lower limit, asked downward: upward
    (-3.0, 1.0, 1.0),                              # far from the upper limit: the unit pulse
])
def test_a_pulse_at_a_limit_goes_the_other_way(base, sign, expected):
    plant = _Plant()
    if base == -3.0:
        plant.input_limits = ((-10.0,), (10.0,))
    assert pulse_scale(plant, np.array([[base]]), 0, 0, sign) == pytest.approx(expected, rel=1e-15)


def test_a_pulse_about_an_input_with_no_room_either_way_is_refused_by_name():
    with pytest.raises(IdentificationError, match=r"input tau = nan at sample 0 lies outside its limits"):
        pulse_scale(_Plant(), np.array([[np.nan]]), 0, 0, 1.0)


def test_norm_optimal_identified_every_trial_under_limits_runs_past_an_input_at_its_limit(fmus, tmp_path):
    """Before, trial 1's input sat at the upper limit 0.4 at sample 0 and the identification about it was refused
    on this and every resume; now it pulses downward there and the run learns."""
    config = tmp_path / "run.toml"
    config.write_text(f'trials = 4\n[plant]\nfmu = "{fmus[2]}"\nstop_time = 2.0\nstep_size = 0.005\n'
                      'input_min = -0.4\ninput_max = 0.4\n[law]\nname = "norm-optimal"\nmodel_update = "every-trial"\n')
    done = pyilc("run", "--config", str(config), "--out", str(tmp_path / "out"), "--no-plots", timeout=300)
    assert done.returncode == 0, done
    rows = [line.split(",") for line in (tmp_path / "out" / "history.csv").read_text().splitlines()[1:]]
    assert len(rows) == 4 and float(rows[-1][2]) < 0.25 * float(rows[0][2])


# ---- the extraction folders of killed runs ---------------------------------------------------------------------


def test_stale_extraction_folders_are_removed_and_live_or_foreign_ones_kept(tmp_path):
    def folder(name: str, lock: bool = True, age: float = 0.0) -> Path:
        path = tmp_path / f"{extraction.PREFIX}{name}"
        path.mkdir()
        (path / "modelDescription.xml").write_text("<x/>")
        if lock:
            (path / extraction.IN_USE).write_text("")
        stamp = time.time() - age
        for p in (path, *path.iterdir()):
            os.utime(p, (stamp, stamp))
        return path

    stale = folder("stale", age=2 * extraction.QUIET_S)
    fresh = folder("fresh")  # being made: its lock not taken yet
    live = folder("live", age=2 * extraction.QUIET_S)
    old_unlocked = folder("old", lock=False, age=2 * extraction.UNLOCKED_STALE_S)
    young_unlocked = folder("young", lock=False, age=extraction.QUIET_S)
    import fcntl
    with open(live / extraction.IN_USE) as holder:
        fcntl.flock(holder, fcntl.LOCK_EX)
        removed = extraction.remove_stale(tmp_path)
    assert sorted(removed) == sorted([stale, old_unlocked])
    assert fresh.exists() and live.exists() and young_unlocked.exists()
    assert not stale.exists() and not old_unlocked.exists()


def test_a_killed_run_leaves_an_extraction_folder_that_the_next_run_removes(fmus, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    config = tmp_path / "run.toml"
    config.write_text(f'trials = 200\n[plant]\nfmu = "{fmus[2]}"\nstop_time = 1.0\nstep_size = 0.005\n'
                      '[law]\nlead_samples = 20\n')
    proc = subprocess.Popen([PYILC, "run", "--config", str(config), "--out", str(tmp_path / "a"), "--no-plots",
                             "--quiet"], env=env, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not (tmp_path / "a" / "history.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = list(tmp.glob(extraction.PREFIX + "*"))
    assert len(left) == 1, left
    stamp = time.time() - 2 * extraction.QUIET_S  # as if killed a while ago
    for p in (left[0], left[0] / extraction.IN_USE):
        os.utime(p, (stamp, stamp))
    done = subprocess.run([PYILC, "run", "--config", str(config), "--trials", "3", "--out",
                           str(tmp_path / "b"), "--no-plots", "--quiet"], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done
    assert list(tmp.glob(extraction.PREFIX + "*")) == []


# ---- what the compiler cannot take, and no compiler left behind ------------------------------------------------


def test_a_learner_too_large_to_compile_is_refused_with_the_estimate_and_nothing_written(fmus, tmp_path):
    """1e7 samples (1e-5 s over 100 s): a 486 MB header that gcc could not compile in 3 GB; refused at once."""
    config = tmp_path / "big.toml"
    config.write_text(f'[plant]\nfmu = "{fmus[2]}"\nstop_time = 100.0\nstep_size = 1e-5\n')
    started = time.monotonic()
    done = pyilc("learner", "--config", str(config), "--out", str(tmp_path / "learner"))
    one_line_error(done, "a learner of 10,000,001 samples would compile 20,000,002 numbers into the FMU's C tables, "
                         "more than the 4,000,000 pyilc gives the C compiler (these would take it about 5.0 GB",
                   "use a larger plant.step_size or a shorter plant.stop_time")
    assert time.monotonic() - started < 20
    assert not (tmp_path / "learner").exists()


def test_the_compiler_ends_with_the_process_that_started_it(tmp_path):
    """kill -9 of the Python process while gcc compiles a large table: the compiler's whole process group (the
    driver, cc1) is gone within seconds, none left as an orphan."""
    numbers = 1_500_000
    (tmp_path / "big.c").write_text("static const double T[] = {\n" + ",\n".join(
        repr(0.1 + i * 1e-7) for i in range(numbers)) + "};\ndouble get(int i) { return T[i]; }\n")
    script = ("from pathlib import Path\nfrom fmu_build.compiler import compile_shared_library\n"
              f"compile_shared_library(Path({str(tmp_path)!r}), ['big.c'], Path({str(tmp_path / 'big.so')!r}))\n")
    parent = subprocess.Popen([sys.executable, "-c", script])
    deadline, group = time.monotonic() + 30, None
    while group is None and time.monotonic() < deadline:  # other children may come and go first (the imports')
        children = Path(f"/proc/{parent.pid}/task/{parent.pid}/children")
        for pid in map(int, children.read_text().split() if children.exists() else []):
            with contextlib.suppress(ProcessLookupError):
                if os.getpgid(pid) == pid:
                    group = pid
        time.sleep(0.05)
    assert group is not None  # the guard leads a process group of its own
    time.sleep(1.0)  # the compiler is at work
    in_group = [p for p in Path("/proc").iterdir() if p.name.isdigit() and _group_of(p) == group]
    assert len(in_group) >= 2, in_group  # the guard and the compiler (and its cc1)
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_group_of(p) == group and _state(p) != "Z"
                                              for p in Path("/proc").iterdir() if p.name.isdigit()):
        time.sleep(0.1)
    left = [p.name for p in Path("/proc").iterdir() if p.name.isdigit() and _group_of(p) == group
            and _state(p) != "Z"]
    assert left == [], f"processes of the compiler's group still running: {left}"
    assert not (tmp_path / "big.so").exists()


def _stat_fields(proc: Path) -> list[str]:
    try:
        return proc.joinpath("stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return []


def _group_of(proc: Path) -> int | None:
    fields = _stat_fields(proc)
    return int(fields[2]) if fields else None


def _state(proc: Path) -> str:
    fields = _stat_fields(proc)
    return fields[0] if fields else "Z"


# ---- what a user with only the package meets -------------------------------------------------------------------


def test_a_missing_fmu_is_named_as_missing_with_how_to_build_the_arm(tmp_path):
    done = pyilc("run", "--fmu", str(tmp_path / "nothere.fmu"), "--out", str(tmp_path / "out"))
    one_line_error(done, "nothere.fmu does not exist; give --fmu or plant.fmu the path of a co-simulation FMU")
    empty = tmp_path / "empty"
    empty.mkdir()
    done = pyilc("run", "--out", "out", cwd=empty)  # the default arm, not built here
    one_line_error(done, "FMU build/fmi2/FlexibleArm.fmu does not exist: build the flexible arm with "
                         "`python -m fmu_build --out build`")
    assert list(empty.iterdir()) == []


def test_a_sweep_without_dask_names_the_extra_to_install(monkeypatch, tmp_path):
    from pyilc.run.sweep import run_sweep
    monkeypatch.setitem(sys.modules, "distributed", None)  # as where the sweep extra is not installed
    with pytest.raises(ConfigError, match=r'which is not installed: pip install "pyilc\[sweep\]"'):
        run_sweep(None, tmp_path / "sweep")


def test_the_ecos_tests_skip_with_the_reason_where_ecos_cannot_load(monkeypatch):
    from conftest import import_ecospy
    monkeypatch.setitem(sys.modules, "ecospy", None)
    with pytest.raises(pytest.skip.Exception, match="it needs Debian's libtbb12"):
        import_ecospy()
