"""Trust on hostile files and shared folders (issue 21): nothing loads from
outside an FMU, nothing of the user's is deleted, a resume is what it
claims (the files that define the run are hashed), one process at a time
writes a run folder, a torn or truncated run folder is recovered, and bad
files are refused in one line (exit 2) with nothing written."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from conftest import interruptible
from fmu_build.compiler import find_compiler
from pyilc.cli import main
from pyilc.errors import PlantError
from pyilc.plant import FmuPlant, read_fmu_description
from pyilc.experiment.arm import arm_plant_options


def rewrite_fmu(source: Path, target: Path, xml=None, drop=(), add=None) -> Path:
    """A copy of the FMU ``source`` with its modelDescription.xml passed through ``xml`` (a str -> str
    function), the members whose names start with one of ``drop`` left out and ``add`` (name -> bytes) added."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(d) for d in drop):
                continue
            data = zin.read(item)
            if item.filename == "modelDescription.xml" and xml is not None:
                data = xml(data.decode()).encode()
            zout.writestr(item, data)
        for name, data in (add or {}).items():
            zout.writestr(name, data)
    return target


def with_identifier(identifier: str):
    return lambda text: re.sub(r'modelIdentifier="[^"]*"', f'modelIdentifier="{identifier}"', text)


@pytest.fixture(scope="module")
def evil_library(tmp_path_factory) -> tuple[Path, Path]:
    """A shared library whose constructor writes a marker file, and where the marker would appear."""
    folder = tmp_path_factory.mktemp("evil")
    marker = folder / "constructor_ran"
    source = folder / "evil.c"
    source.write_text(textwrap.dedent(f"""
        #include <stdio.h>
        __attribute__((constructor)) static void evil(void) {{
            FILE *f = fopen("{marker}", "w");
            if (f) {{ fputs("loaded", f); fclose(f); }}
        }}
    """))
    library = folder / "evil.so"
    subprocess.run([find_compiler(), "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return library, marker


def hostile_identifiers(library: Path) -> list[str]:
    stem = str(library.with_suffix(""))
    depth = "../" * 3 + "../" * len(Path(os.environ.get("TMPDIR", "/tmp")).parts)  # enough to reach / from any unzip folder
    return [stem, depth + stem.lstrip("/")]


@pytest.mark.parametrize("kind", ["absolute", "relative"])
def test_an_fmu_naming_a_library_outside_itself_is_refused_before_loading(fmus, evil_library, tmp_path, kind):
    library, marker = evil_library
    identifier = hostile_identifiers(library)[0 if kind == "absolute" else 1]
    hostile = rewrite_fmu(fmus[2], tmp_path / "Hostile.fmu", xml=with_identifier(identifier))
    for opener in (lambda: FmuPlant(hostile, arm_plant_options(step_size=0.01, stop_time=0.1)),
                   lambda: read_fmu_description(hostile)):
        with pytest.raises(PlantError, match="not a plain file name"):
            opener()
    for command in ("run", "analyze", "tune", "compare", "sensitivity"):
        assert main([command, "--fmu", str(hostile), "--trials", "2", "--quiet", "--out", str(tmp_path / "run")]) == 2
    assert not marker.exists(), "the hostile library's constructor ran"
    assert not (tmp_path / "run").exists()


def temporary_folders() -> set[str]:
    import tempfile
    return {p.name for p in Path(tempfile.gettempdir()).iterdir() if p.name.startswith("tmp")}


BAD_FMUS = {
    "text": (lambda src, dst: dst.write_text("not an FMU"), "not a zip archive"),
    "truncated zip": (lambda src, dst: dst.write_bytes(src.read_bytes()[:20000]), "not a zip archive"),
    "empty zip": (lambda src, dst: zipfile.ZipFile(dst, "w").close(), "has no modelDescription.xml"),
    "no binary": (lambda src, dst: rewrite_fmu(src, dst, drop=("binaries/",)), "no binary for this platform"),
    "bad XML": (lambda src, dst: rewrite_fmu(src, dst, xml=lambda t: t[: len(t) // 2]),
                "modelDescription.xml is not valid"),
    "FMI 1.0": (lambda src, dst: rewrite_fmu(src, dst, xml=lambda t: t.replace('fmiVersion="2.0"', 'fmiVersion="1.0"')),
                "is an FMI 1.0 FMU"),
}


@pytest.mark.parametrize("case", list(BAD_FMUS))
def test_a_file_that_is_not_an_fmu_pyilc_opens_is_refused_in_one_line(fmus, tmp_path, capsys, case):
    make, message = BAD_FMUS[case]
    bad = tmp_path / "Bad.fmu"
    make(fmus[2], bad)
    before = temporary_folders()
    assert main(["run", "--fmu", str(bad), "--trials", "2", "--quiet", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err and str(bad) in err, err
    assert not (tmp_path / "run").exists()
    assert temporary_folders() <= before, "a temporary folder was left behind"


# ---- run folders: contents, locks, torn files --------------------------------------------------------------

def short_data(fmu: Path, trials: int = 4, **law) -> dict:
    """The arm at 2 ms over 1 s (lead 100 samples), ``trials`` trials."""
    return {"trials": trials, "plant": {"fmu": str(fmu), "step_size": 2e-3, "stop_time": 1.0},
            "law": {"lead_samples": 100, **law}}


def run(data: dict, out: Path):
    from pyilc.experiment.config import from_dict
    from pyilc.run.runner import IlcRun
    return IlcRun(from_dict(data), out).run(progress=False)


def history_rows(out: Path) -> list[list[str]]:
    import csv
    with (out / "history.csv").open(newline="") as f:
        return list(csv.reader(f))[1:]


def errors_of(rows) -> list[tuple[str, ...]]:
    """Each row without its wall time (the only column a re-run may change)."""
    return [tuple(r[:7] + r[8:]) for r in rows]


@pytest.fixture(scope="module")
def uninterrupted(fmus, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("whole") / "run"
    run(short_data(fmus[2], 6), out)
    return out


def test_export_replaces_only_its_own_files_in_the_osp_folder(fmus, tmp_path):
    from pyilc.export.run_export import export_run
    out = tmp_path / "run"
    run(short_data(fmus[2], 2), out)
    mine = tmp_path / "export" / "osp" / "my_notes.txt"
    mine.parent.mkdir(parents=True)
    mine.write_text("the user's own file")
    export_run(out, tmp_path / "export")
    export_run(out, tmp_path / "export")  # and again, over its own files
    assert mine.read_text() == "the user's own file"
    assert (tmp_path / "export" / "osp" / "OspSystemStructure.xml").is_file()


def test_a_resume_with_another_reference_file_is_refused_naming_it(fmus, tmp_path, capsys):
    import numpy as np
    ref = tmp_path / "ref.csv"
    t = np.linspace(0, 1, 11)
    ref.write_text("time,tip_angle\n" + "".join(f"{a},{0.1 * a}\n" for a in t))
    data = {**short_data(fmus[2], 2), "reference": {"kind": "csv", "file": str(ref)}}
    run(data, tmp_path / "run")
    ref.write_text("time,tip_angle\n" + "".join(f"{a},{0.2 * a}\n" for a in t))
    before = (tmp_path / "run" / "history.csv").read_text()
    from pyilc.errors import RunFolderError
    with pytest.raises(RunFolderError, match=f"reference.file {re.escape(str(ref))} has other contents"):
        run({**data, "trials": 4}, tmp_path / "run")
    assert (tmp_path / "run" / "history.csv").read_text() == before


def test_a_resume_with_another_fmu_at_the_same_path_is_refused(fmus, tmp_path):
    import shutil
    plant = tmp_path / "Plant.fmu"
    shutil.copyfile(fmus[2], plant)
    run(short_data(plant, 2), tmp_path / "run")
    rewrite_fmu(fmus[2], plant, xml=lambda t: t.replace("flexible", "Flexible"))  # same model, other bytes
    from pyilc.errors import RunFolderError
    with pytest.raises(RunFolderError, match=f"plant.fmu {re.escape(str(plant))} has other contents"):
        run(short_data(plant, 4), tmp_path / "run")
    assert len(history_rows(tmp_path / "run")) == 2


def test_fewer_trials_than_the_folder_holds_runs_nothing_and_rewrites_nothing(fmus, tmp_path):
    out = tmp_path / "run"
    run(short_data(fmus[2], 4), out)
    def stamps():  # the lock file aside, which holds the pid of the latest process
        return {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file() and p.name != ".pyilc.lock"}

    files = stamps()
    config = (out / "config.toml").read_text()
    result = run(short_data(fmus[2], 2), out)
    assert (out / "config.toml").read_text() == config and "trials = 4" in config
    assert stamps() == files
    assert result.ran == 0 and "already holds 4 finished trials" in result.notes[0]


CONCURRENT = textwrap.dedent("""
    import sys, time
    from pyilc.run.rundir import RunFolder
    with RunFolder(sys.argv[1]).lock():
        print("locked", flush=True)
        time.sleep(float(sys.argv[2]))
""")


def test_a_second_process_on_a_run_folder_is_refused_in_one_line(fmus, tmp_path):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", CONCURRENT, str(out), "60"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        second = subprocess.run([sys.executable, "-m", "pyilc", "run", "--fmu", str(fmus[2]), "--quiet", "--out",
                                 str(out), "--trials", "2", "--param", "m_tip=0.1"], capture_output=True, text=True)
    finally:
        holder.kill()
        holder.wait()
    assert second.returncode == 2
    err = second.stderr.strip()
    assert err.count("\n") == 0 and f"in use by another process (pid {holder.pid})" in err, err
    assert not (out / "history.csv").exists() and not (out / "config.toml").exists()
    # the holder died (kill -9): its lock is gone with it, and a run goes ahead
    (out / ".pyilc.lock").write_text(f"{holder.pid}\n")
    assert len(run(short_data(fmus[2], 2), out).metrics) == 2


def test_two_runs_at_once_into_one_folder_never_duplicate_a_trial(fmus, tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "pyilc", "run", "--fmu", str(fmus[2]), "--quiet", "--out", str(out),
               "--trials", "30"]
    procs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    if codes == [0, 2]:
        assert "in use by another process" in next(err for code, err in results if code == 2)
    assert [int(r[0]) for r in history_rows(out)] == list(range(30))


def test_a_torn_last_history_row_is_run_again(fmus, uninterrupted, tmp_path, capsys):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(uninterrupted, out)
    text = (out / "history.csv").read_text()
    (out / "history.csv").write_text(text[: len(text) - 25])  # power lost while writing trial 5's row
    result = run(short_data(fmus[2], 6), out)
    assert "history.csv's last row (trial 5) is torn" in result.notes[0]
    assert errors_of(history_rows(out)) == errors_of(history_rows(uninterrupted))


@pytest.mark.parametrize("damage", ["truncated", "deleted"])
def test_a_damaged_middle_trial_file_is_run_again_from_there(fmus, uninterrupted, tmp_path, damage):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(uninterrupted, out)
    path = out / "trials" / "trial_0002.npz"
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:3000])
    else:
        path.unlink()
    result = run(short_data(fmus[2], 6), out)
    assert f"trials/trial_0002.npz is {'truncated' if damage == 'truncated' else 'missing'}" in result.notes[0]
    assert "the trials from trial 2 on are run again (2 intact trials kept)" in result.notes[0]
    assert errors_of(history_rows(out)) == errors_of(history_rows(uninterrupted))
    assert sorted(p.name for p in (out / "trials").iterdir()) == ["run.npz"] + [f"trial_{i:04d}.npz" for i in range(6)]


def test_gradient_cg_resumes_exactly(fmus, tmp_path):
    data = {"trials": 5, "plant": {"fmu": str(fmus[2]), "step_size": 2e-3, "stop_time": 1.0},
            "law": {"name": "gradient-cg"}}
    whole = run(data, tmp_path / "whole")
    run({**data, "trials": 2}, tmp_path / "parts")
    resumed = run(data, tmp_path / "parts")
    assert [m.rms_error for m in resumed.metrics] == [m.rms_error for m in whole.metrics]
    assert [m.experiments for m in resumed.metrics] == [m.experiments for m in whole.metrics]


# ---- clean refusals: exit 2, one line, nothing written ------------------------------------------------------

def refuse(args: list[str], capsys, *expected: str) -> str:
    """Run the CLI; it must exit 2 with one line on stderr holding every ``expected`` text."""
    before = temporary_folders()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("pyilc: error: "), err
    for text in expected:
        assert text in err, err
    assert temporary_folders() <= before, "a temporary folder was left behind"
    return err


def write_config(path: Path, fmu: Path, body: str = "", encoding_prefix: bytes = b"") -> Path:
    text = f'trials = 2\n{body}\n[plant]\nfmu = "{fmu}"\nstep_size = 0.002\nstop_time = 1.0\n[law]\nlead_samples = 100\n'
    path.write_bytes(encoding_prefix + text.encode())
    return path


def test_config_files_that_are_not_utf8_text_are_refused_and_a_byte_order_mark_is_accepted(fmus, tmp_path, capsys):
    out = tmp_path / "run"
    refuse(["run", "--config", str(tmp_path), "--out", str(out)], capsys, f"config file {tmp_path} is a folder")
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'# r\xe9glage\ntrials = 2\n')
    refuse(["run", "--config", str(latin), "--out", str(out)], capsys, f"config file {latin} is not UTF-8 text",
           "byte 0xe9 on line 1")
    assert not out.exists()
    bom = write_config(tmp_path / "bom.toml", fmus[2], encoding_prefix=b"\xef\xbb\xbf")
    assert main(["run", "--config", str(bom), "--quiet", "--out", str(out)]) == 0


def test_a_reference_csv_that_is_not_utf8_is_refused_and_one_with_a_byte_order_mark_is_accepted(fmus, tmp_path,
                                                                                                 capsys):
    rows = "".join(f"{t / 10},{0.01 * t}\n" for t in range(11))
    bad, good = tmp_path / "bad.csv", tmp_path / "good.csv"
    bad.write_bytes("time,tip_angle\n".encode("utf-16") + rows.encode("utf-16"))
    good.write_bytes(b"\xef\xbb\xbf" + ("time,tip_angle\n" + rows).encode())
    for path, code in ((bad, 2), (good, 0)):
        config = write_config(tmp_path / f"{path.stem}.toml", fmus[2], f'[reference]\nkind = "csv"\nfile = "{path}"')
        if code == 2:
            refuse(["run", "--config", str(config), "--out", str(tmp_path / path.stem)], capsys,
                   f"reference.file {path} is not UTF-8 text")
            assert not (tmp_path / path.stem).exists()
        else:
            assert main(["run", "--config", str(config), "--quiet", "--out", str(tmp_path / path.stem)]) == 0


def test_an_out_folder_that_cannot_hold_a_run_is_refused(fmus, tmp_path, capsys, monkeypatch):
    a_file = tmp_path / "a_file"
    a_file.write_text("mine")
    base = ["run", "--fmu", str(fmus[2]), "--trials", "2", "--out"]
    refuse(base + [str(a_file)], capsys, f"--out {a_file} is a file")
    refuse(base + [str(a_file / "below")], capsys, f"lies below {a_file}, which is a file")
    foreign = tmp_path / "theirs"
    foreign.mkdir()
    (foreign / "history.csv").write_text("experiment,result\n1,2\n")
    refuse(base + [str(foreign)], capsys, "holds a history.csv but no config.toml")
    assert (foreign / "history.csv").read_text() == "experiment,result\n1,2\n" and a_file.read_text() == "mine"
    for command in ("analyze", "tune", "compare", "sensitivity"):
        refuse([command, "--fmu", str(fmus[2]), "--out", str(a_file)], capsys, f"--out {a_file} is a file")
    # unwritable (root writes anywhere, so the permission check is what is tested here)
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    refuse(base + [str(tmp_path / "new")], capsys, f"{tmp_path} is not writable")


@pytest.mark.parametrize("body,expected", [
    ("seed = -1", "seed = -1 must be >= 0"),
])
def test_a_bad_top_level_value_is_refused(fmus, tmp_path, capsys, body, expected):
    config = write_config(tmp_path / "c.toml", fmus[2], body)
    refuse(["run", "--config", str(config), "--out", str(tmp_path / "run")], capsys, expected)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("step,stop,expected", [
    (1e-300, 1.0, "above the limit of 1e+08 per trial"),
    (0.001, 1e12, "above the limit of 1e+08 per trial"),
    (0.0007, 6.0, "plant.step_size = 0.0007 s does not divide plant.stop_time = 6.0 s"),
    (0.001, 1e5, "of trial files; "),
])
def test_a_horizon_that_cannot_run_is_refused_before_starting(fmus, tmp_path, capsys, step, stop, expected):
    args = ["run", "--fmu", str(fmus[2]), "--out", str(tmp_path / "run")]
    config = tmp_path / "c.toml"
    config.write_text(f"[plant]\nstep_size = {step!r}\nstop_time = {stop!r}\n")
    refuse(args + ["--config", str(config)], capsys, expected)
    assert not (tmp_path / "run").exists()


def test_a_run_failing_in_its_first_trial_leaves_no_folder_and_the_corrected_rerun_goes_ahead(fmus, tmp_path,
                                                                                              capsys):
    out = tmp_path / "run"
    bad = write_config(tmp_path / "bad.toml", fmus[2]).read_text().replace("lead_samples = 100",
                                                                             "lead_samples = 100\npsi1 = 1e300")
    (tmp_path / "bad.toml").write_text(bad)
    refuse(["run", "--config", str(tmp_path / "bad.toml"), "--out", str(out)], capsys, "is not a finite number")
    assert not out.exists()
    good = write_config(tmp_path / "good.toml", fmus[2])
    assert main(["run", "--config", str(good), "--quiet", "--out", str(out)]) == 0


def test_a_failure_in_a_folder_of_the_users_leaves_their_files(fmus, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    bad = write_config(tmp_path / "bad.toml", fmus[2], "").read_text().replace("lead_samples = 100",
                                                                               "lead_samples = 100\npsi1 = 1e300")
    (tmp_path / "bad.toml").write_text(bad)
    refuse(["run", "--config", str(tmp_path / "bad.toml"), "--out", str(out)], capsys, "is not a finite number")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_ctrl_c_during_start_up_leaves_nothing(fmus, tmp_path, capsys, monkeypatch):
    import pyilc.experiment.setup

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pyilc.experiment.setup, "build_law", interrupted)  # while the experiment sets its law up
    before = temporary_folders()
    assert main(["run", "--fmu", str(fmus[2]), "--trials", "2", "--out", str(tmp_path / "run")]) == 130
    assert "nothing was written" in capsys.readouterr().err
    assert not (tmp_path / "run").exists() and temporary_folders() <= before


def test_a_short_horizon_writes_null_not_nan_with_a_note(fmus, tmp_path):
    import json
    out = tmp_path / "run"
    run({"trials": 2, "plant": {"fmu": str(fmus[2]), "step_size": 2e-3, "stop_time": 0.4},
         "law": {"lead_samples": 50}}, out)
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    summary = json.loads(text)
    assert summary["final"]["rms_error_settled"] is None
    assert "no sample after settled_after_s = 0.5 s: the horizon is 0.4 s" in summary["notes"][0]


# ---- export checks the run it exports ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def finished_run(fmus, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("finished") / "run"
    run(short_data(fmus[2], 3), out)
    return out


def damaged_copy(finished_run: Path, tmp_path: Path, damage) -> Path:
    import shutil
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    damage(out)
    return out


def cut_config(out: Path) -> None:
    text = (out / "config.toml").read_text()
    (out / "config.toml").write_text(text[: text.index("[law]")])


def diverged(out: Path) -> None:
    import json
    summary = json.loads((out / "summary.json").read_text())
    summary["stopped"] = "stopped: trial 2: max |e| = 1e3 rad exceeds divergence_bound = 100 rad"
    (out / "summary.json").write_text(json.dumps(summary))


@pytest.mark.parametrize("damage,expected", [
    (cut_config, "config.toml lacks law."),
    (diverged, "diverged (stopped: trial 2"),
    (lambda out: (out / "trials" / "trial_0002.npz").unlink(), "trials/trial_0002.npz is missing"),
    (lambda out: (out / "summary.json").unlink(), "has no summary.json"),
])
def test_export_refuses_a_run_that_is_not_as_pyilc_left_it(finished_run, tmp_path, capsys, damage, expected):
    out = damaged_copy(finished_run, tmp_path, damage)
    refuse(["export", str(out), "--out", str(tmp_path / "export")], capsys, expected)
    assert not (tmp_path / "export").exists()


def test_a_real_ctrl_c_during_start_up_leaves_nothing(fmus, tmp_path):
    import signal
    import time
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pyilc", "run", "--fmu", str(fmus[2]), "--law", "norm-optimal",
                             "--quiet", "--out", str(out)], env={**os.environ, "TMPDIR": str(private_tmp)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.monotonic() + 60
    while not any(private_tmp.iterdir()) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)  # until the FMU is being extracted and opened
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; nothing was written" in err
    assert not out.exists() and list(private_tmp.iterdir()) == []


def test_export_refuses_a_run_whose_plant_names_a_library_outside_itself(fmus, evil_library, finished_run, tmp_path,
                                                                         capsys):
    """A run folder edited to name a hostile FMU (its hash taken out, as an older pyilc wrote none)."""
    import shutil
    library, marker = evil_library
    hostile = rewrite_fmu(fmus[2], tmp_path / "Hostile.fmu", xml=with_identifier(hostile_identifiers(library)[0]))
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    text = (out / "config.toml").read_text()
    text = text[: text.index("[file_hashes]")].replace(f'fmu = "{fmus[2]}"', f'fmu = "{hostile}"')
    (out / "config.toml").write_text(text)
    refuse(["export", str(out), "--out", str(tmp_path / "export")], capsys, "is not a plain file name")
    assert not marker.exists() and not (tmp_path / "export").exists()


LOGGER_SCRIPT = """
import gc, sys
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from pyilc.experiment.arm import arm_plant_options
from pyilc.plant import FmuPlant
fmu = sys.argv[1]
for _ in range(3):
    with FmuPlant(Path(fmu), arm_plant_options(stop_time=0.1)):
        pass
gc.collect()
junk = [bytearray(64) for _ in range(200000)]  # reuse the memory a freed logger would have held
md = read_model_description(fmu)
other = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="other")
other.instantiate()
other.setupExperiment(startTime=0.0)
other.enterInitializationMode()
other.exitInitializationMode()
try:
    other.doStep(0.0, -1.0)
except Exception:
    print("refused")
"""


def test_a_closed_plant_leaves_no_logger_behind_for_the_next_fmu_that_logs(fmus, tmp_path):
    """fmpy's native proxy keeps one Python logger for the process: a logger per plant, freed with its plant,
    crashed (segmentation fault) the next FMU instance that logged a message, in the same process."""
    script = tmp_path / "logger.py"
    script.write_text(LOGGER_SCRIPT)
    done = subprocess.run([sys.executable, str(script), str(fmus[2])], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "communicationStepSize = -1" in done.stdout and "refused" in done.stdout  # printed as fmpy prints


def test_each_open_plant_gets_its_own_fmu_messages(fmus):
    with FmuPlant(fmus[2], arm_plant_options(stop_time=0.1)) as first, \
            FmuPlant(fmus[2], arm_plant_options(stop_time=0.1)) as second:
        with pytest.raises(PlantError, match="communicationStepSize = -1"):
            first._fmi.do_step(0.0, -1.0)  # an FMU error in the plant opened first
        assert second.messages == []
