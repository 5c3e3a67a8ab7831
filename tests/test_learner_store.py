"""The learner's store is its own folder and nothing else: the learner FMU
writes only into a folder that does not exist, is empty, or holds a store it
made; a run folder, a user's folder, the working directory, a store whose
files disagree or are torn is refused at initialisation with an FMI error
whose logged message names the folder, and nothing in it changes. pyilc's
reading of a store (``read_store``, ``pyilc learner --report``, ``pyilc
export``) refuses the same stores in one line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_export import omsimulator
from test_learner import learner_instance, simulate, store_history

from pyilc.experiment.config import for_law
from pyilc.export.learner import build_learner
from pyilc.export.learner_store import StoreError, read_store
from pyilc.run.runner import IlcRun

STOP = 1.0


@pytest.fixture(scope="module")
def learner(fmus, tmp_path_factory):
    """A cl-pd learner on the FMI 2 arm over a 1 s horizon, and a 3-trial store it learned."""
    out = tmp_path_factory.mktemp("learner_store")
    config = for_law({"trials": 5, "plant": {"fmu": str(fmus[2]), "stop_time": STOP}, "law": {}}, "cl-pd")
    build = build_learner(config, out / "learner")
    store = out / "store"
    for _ in range(3):
        simulate(build, 2, store, config)
    assert len(store_history(store)) == 3
    return config, build, store


def snapshot(folder: Path) -> dict[str, tuple[bytes | None, int]]:
    """Every entry below ``folder``: a file's bytes (None for a folder) and its mode."""
    found = {}
    for path in sorted(folder.rglob("*")):
        st = path.lstat()
        found[str(path.relative_to(folder))] = (path.read_bytes() if path.is_file() else None, st.st_mode)
    return found


def refused(build, store: Path | str, *reasons: str) -> None:
    """An FMI 3 learner on ``store`` is refused at initialisation, each of ``reasons`` in its logged message."""
    messages: list[str] = []
    slave = learner_instance(build.fmus[3], "refused", Path(store), messages)
    with pytest.raises(Exception, match="ExitInitializationMode"):
        slave.exitInitializationMode()
    slave.freeInstance()
    assert any(all(reason in m for reason in reasons) for m in messages), messages


def copy_of(store: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "store"
    shutil.copytree(store, copy)
    return copy


def test_a_run_folder_is_refused_and_left_as_it_was(learner, tmp_path):
    config, build, _ = learner
    run_dir = tmp_path / "run"
    IlcRun(config, run_dir).run(progress=False, plots=False)
    before = snapshot(run_dir)
    refused(build, run_dir, "is not a learner's store")
    assert snapshot(run_dir) == before
    assert IlcRun(config, run_dir).run(progress=False, plots=False).history.rms_error.size == 5


def test_a_users_folder_the_working_directory_and_the_root_are_refused_and_left_as_they_were(learner, tmp_path,
                                                                                              monkeypatch):
    _, build, _ = learner
    users = tmp_path / "mine"
    users.mkdir()
    (users / "config.toml").write_text("my = 'settings'\n")
    (users / "history.csv").write_text("my,own\n1,2\n")
    before = snapshot(users)
    refused(build, users, f"store = '{users}' holds ", "config.toml", "history.csv", " and no learner.txt: it is "
            "not a learner's store")
    assert snapshot(users) == before
    monkeypatch.chdir(users)
    refused(build, ".", "store = '.' holds")
    assert snapshot(users) == before
    root = set(os.listdir("/"))
    refused(build, "/", "store = '/' holds")
    assert set(os.listdir("/")) == root
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    refused(build, a_file, "is a file, not a folder")
    assert a_file.read_text() == "x"


def test_a_new_an_empty_and_a_locked_but_empty_folder_are_taken(learner, tmp_path):
    config, build, _ = learner
    for store in (tmp_path / "store", tmp_path / "empty", tmp_path / "locked"):
        if store.name != "store":
            store.mkdir()
        if store.name == "locked":
            (store / ".pyilc.lock").write_text("12345\n")
        simulate(build, 2, store, config)
        assert len(store_history(store)) == 1


@pytest.mark.parametrize("damage, reason", [
    ("learner.txt deleted", "and more and no learner.txt"),
    ("trials 0", "is not a learner's state"),
    ("trials 99999999999999999999", "is not a learner's state"),
    ("trials 2", "learner.txt counts 2 trials, "),
    ("no configuration_sha256 line", "is not a learner's state"),  # pyilc's reader took both before ilc_store.h
    ("cos_beta inf", "is not a learner's state"),
    ("history cut to 60 %", "its last row is torn"),
    ("history emptied", "its header is not the learner's"),
    ("history garbage", "its header is not the learner's"),
    ("history a row twice", "the row is not the next trial's: trial 2"),
    ("history unreadable", "history.csv cannot be read"),
    ("u_ff.csv cut", "u_ff.csv is not the store's table"),
    ("config.toml edited", "config.toml is not the configuration this learner was made from"),
])
def test_a_store_whose_files_disagree_is_refused_and_left_as_it_was(learner, tmp_path, damage, reason):
    """Each damage refused at initialisation, the store unchanged; read_store refuses it in one line too."""
    _, build, original = learner
    store = copy_of(original, tmp_path)
    history, state = store / "history.csv", store / "learner.txt"
    text = history.read_text()
    if damage == "learner.txt deleted":
        state.unlink()
    elif damage.startswith("trials"):
        state.write_text(state.read_text().replace("trials 3\n", damage + "\n"))
    elif damage == "no configuration_sha256 line":
        state.write_text("".join(line for line in state.read_text().splitlines(keepends=True)
                                 if not line.startswith("configuration_sha256 ")))
    elif damage == "cos_beta inf":
        lines = state.read_text().splitlines(keepends=True)
        state.write_text("".join("cos_beta inf\n" if line.startswith("cos_beta ") else line for line in lines))
    elif damage == "history cut to 60 %":
        history.write_text(text[:int(0.6 * len(text))])
    elif damage == "history emptied":
        history.write_text("")
    elif damage == "history garbage":
        history.write_bytes(os.urandom(300))
    elif damage == "history a row twice":
        lines = text.splitlines(keepends=True)
        history.write_text("".join(lines[:3] + [lines[2]]))
    elif damage == "history unreadable":  # as root a mode of 000 is still read: a folder in its place
        history.unlink()
        history.mkdir()
    elif damage == "u_ff.csv cut":
        u_ff = store / "u_ff.csv"
        u_ff.write_text(u_ff.read_text()[:500])
    elif damage == "config.toml edited":
        config_file = store / "config.toml"
        config_file.write_text(config_file.read_text() + "# edited\n")
    before = snapshot(store)
    refused(build, store, reason)
    assert snapshot(store) == before
    if damage not in ("config.toml edited",):  # pyilc reads the configuration from config.toml itself
        with pytest.raises(StoreError) as error:
            read_store(store)
        assert "\n" not in str(error.value)
        if damage not in ("learner.txt deleted", "u_ff.csv cut"):  # the state and history: the learner's own check
            assert reason in str(error.value)
    assert snapshot(store) == before


def test_pyilc_learner_report_and_export_refuse_a_torn_store_in_one_line(learner, tmp_path):
    _, _, original = learner
    store = copy_of(original, tmp_path)
    text = (store / "history.csv").read_text()
    (store / "history.csv").write_text(text[:int(0.6 * len(text))])
    pyilc = Path(sys.executable).with_name("pyilc")
    for command in (["learner", "--report", str(store)], ["export", str(store), "--out", str(tmp_path / "x")]):
        done = subprocess.run([str(pyilc), *command], capture_output=True, text=True)
        assert done.returncode == 2, done
        assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert "history.csv" in done.stderr
    assert not (tmp_path / "x").exists()


def test_reading_a_store_a_simulation_holds_names_that_simulation(learner, tmp_path):
    """The lock file names its holder while it holds the lock, and nobody after: read_store, refused while a
    learner instance of this process holds the store, names this process's pid and says when to read it."""
    from pyilc.errors import RunFolderError
    config, build, original = learner
    store = copy_of(original, tmp_path)
    read_store(store)  # a reader before: it leaves no pid behind
    assert (store / ".pyilc.lock").read_text() == ""
    messages: list[str] = []
    holder = learner_instance(build.fmus[3], "holder", store, messages)
    holder.exitInitializationMode()
    with pytest.raises(RunFolderError, match=f"in use by another process \\(pid {os.getpid()}\\); a simulation is "
                                             "learning in the store: read it when that simulation has ended"):
        read_store(store)
    holder.terminate()
    holder.freeInstance()
    assert (store / ".pyilc.lock").read_text() == ""
    assert len(read_store(store).history) == 3


def pyilc(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).with_name("pyilc")), *args], capture_output=True, text=True,
                          cwd=cwd)


def test_the_check_after_a_simulation_fails_in_one_line_when_it_did_not_count(learner, tmp_path):
    """`pyilc learner --report STORE --expect-trials N --no-plots`, the check of the documented loop: exit 0 and
    no figure when the store holds N trials, exit 2 with one line naming both counts when it does not, and when
    the folder is not a store at all."""
    _, _, original = learner
    store = copy_of(original, tmp_path)
    done = pyilc("learner", "--report", str(store), "--expect-trials", "3", "--no-plots")
    assert done.returncode == 0 and "3 trials" in done.stdout, done
    assert not (store / "convergence.png").exists()
    done = pyilc("learner", "--report", str(store), "--expect-trials", "4", "--no-plots")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done
    assert "holds 3 trials, not 4: the last simulation did not count" in done.stderr
    users = tmp_path / "mine"
    users.mkdir()
    (users / "notes.txt").write_text("mine\n")
    done = pyilc("learner", "--report", str(users), "--expect-trials", "1", "--no-plots")
    assert done.returncode == 2 and "is not a learner's store" in done.stderr, done


@pytest.mark.skipif(omsimulator() is None, reason="OMSimulator is not installed: set OMSIMULATOR to its program "
                                                   "or put it on PATH")
def test_omsimulator_prints_the_refusal_and_the_check_stops_the_loop(learner, tmp_path):
    """OMSimulator exits 0 when the learner refuses a user's folder as its store; it prints the learner's reason,
    the folder is unchanged, and the documented check exits 2."""
    config, build, _ = learner
    store = tmp_path / "ilc_store"
    store.mkdir()
    (store / "notes.txt").write_text("mine\n")
    before = snapshot(store)
    proc = subprocess.run([omsimulator(), f"--stopTime={STOP:g}", str(build.ssp)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc
    assert "holds notes.txt and no learner.txt: it is not a learner's store" in proc.stdout + proc.stderr
    assert snapshot(store) == before
    assert pyilc("learner", "--report", "ilc_store", "--expect-trials", "1", "--no-plots", cwd=tmp_path).returncode == 2


def test_the_store_is_read_by_the_learners_own_c_and_where_that_cannot_be_built_the_reader_says_so(learner, tmp_path,
                                                                                                  monkeypatch):
    """read_store runs ilc_store.h, the reader and roll-forward the learner compiles: a commit left in commit/ is
    moved into place and pending/ removed as the learner's setup would, the gains read back as the simulation set
    them. Without a C compiler (a module that cannot be built) it is a StoreError naming why, the store as it was."""
    from pyilc import native
    from pyilc.export import learner_store
    _, _, original = learner
    store = copy_of(original, tmp_path)
    (store / "commit").mkdir()
    os.replace(store / "u_ff.csv", store / "commit" / "u_ff.csv")  # a commit the last simulation did not finish
    (store / "pending").mkdir()
    (store / "pending" / "history.csv").write_text("half a trial")
    read = read_store(store)
    assert (store / "u_ff.csv").exists() and not (store / "commit").exists() and not (store / "pending").exists()
    assert read.trials == 3 and read.gains and all(isinstance(v, float) for v in read.gains.values())
    assert read.gains == {line.split()[1]: float(line.split()[2]) for line in
                          (store / "learner.txt").read_text().splitlines() if line.startswith("gain ")}
    broken = native.NativeModule("_pyilc_broken_store", "void f(void);", "this is not C")
    monkeypatch.setattr(learner_store, "STORE", broken)
    before = sorted(p.name for p in store.iterdir())
    with pytest.raises(StoreError, match="needs its C reader .ilc_store.h., which cannot be built here: "):
        read_store(store)
    assert sorted(p.name for p in store.iterdir()) == before
