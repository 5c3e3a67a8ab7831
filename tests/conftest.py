"""Session fixtures: each FMU is built once per test session (once per
worker where the suite runs on several, ``make test``'s pytest-xdist), and
each worker's temporary folder of its own."""

from __future__ import annotations

import os
import signal
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import pytest


def _private_temporary_folder() -> None:
    """A worker of a parallel run (pytest-xdist) gets a temporary folder of its own, before anything asks for one:
    the tests that check a run leaves no temporary folder behind would otherwise see the other workers'."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if not worker:
        return
    private = Path(tempfile.gettempdir()) / f"pyilc-tests-{os.getppid()}-{worker}"
    private.mkdir(exist_ok=True)
    os.environ["TMPDIR"] = str(private)
    tempfile.tempdir = None  # gettempdir() reads TMPDIR again


_private_temporary_folder()


def pytest_unconfigure(config) -> None:
    """A worker's temporary folder removed with what is left in it (the extracted FMUs' caches)."""
    if os.environ.get("PYTEST_XDIST_WORKER") and Path(tempfile.gettempdir()).name.startswith("pyilc-tests-"):
        import shutil
        shutil.rmtree(tempfile.gettempdir(), ignore_errors=True)

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "examples"))  # fmpy_master, the co-simulation master

from fmu_build.builder import build_all  # noqa: E402
from fmu_build.flexible_arm import FLEXIBLE_ARM  # noqa: E402


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with fmi2/FlexibleArm.fmu and fmi3/FlexibleArm.fmu, built once."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(FLEXIBLE_ARM, out)
    return out


@pytest.fixture(scope="session")
def fmus(fmu_dir) -> dict[int, Path]:
    return {v: fmu_dir / f"fmi{v}" / "FlexibleArm.fmu" for v in (2, 3)}


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmu(request, fmus) -> Path:
    """Each test using this runs once per FMI version."""
    return fmus[request.param]


@pytest.fixture(scope="session")
def foreign_fmus(tmp_path_factory) -> dict[str, Path]:
    """FMUs that are not ours, built once per session with pythonfmu, as a
    user builds the example plants (``python -m fmu_build example``):
    ``msd`` (mass-spring-damper, input F, outputs x and v), ``tanks``
    (two inputs q1, q2, two outputs h1, h2) and ``valve`` (a nonlinear
    valve: current i and supply pressure p_supply in, spool x and flow q out)."""
    from fmu_build.examples import build_example
    out = tmp_path_factory.mktemp("foreign")
    built = {key: build_example(name, out)[0] for key, name in
             (("msd", "mass-spring-damper"), ("tanks", "coupled-tanks"), ("valve", "valve-actuator"))}
    return built


def import_ecospy():
    """ecospy, the ecos importer's Python package; the calling test is skipped, with the reason, where it cannot be
    loaded (its library needs Debian's libtbb12, which .ci/run installs and `make` does not)."""
    try:
        import ecospy
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecos cannot be loaded here ({exc}): it needs Debian's libtbb12 (apt-get install libtbb12; "
                    ".ci/run installs it)")
    return ecospy


def interruptible() -> None:
    """A child process's ``preexec_fn``: Ctrl-C (SIGINT) as a terminal delivers it, whatever the test runner's own
    disposition (a shell's background job, as ``make test &`` is, starts with SIGINT ignored, which the child would
    inherit, and a Python started so never raises KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_cluster(home: Path, workers: int = 2):
    """A Dask scheduler and ``workers`` single-threaded workers started with
    Dask's own ``dask scheduler`` / ``dask worker``, each in a folder of its
    own under ``home`` (not the client's), so they share nothing with the
    client but the installed environment; yields the scheduler's address and
    the worker processes, and ends them all."""
    import os
    import signal
    import subprocess
    dask = Path(sys.executable).parent / "dask"
    home.mkdir(parents=True)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    processes = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                   "--no-dashboard"], cwd=home, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)]
    started = []
    for i in range(workers):
        folder = home / f"worker{i}"
        folder.mkdir()
        started.append(subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-nanny",
                                         "--no-dashboard", "--local-directory", str(folder)], cwd=folder, env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    processes += started
    try:
        yield address, started
    finally:
        for process in processes:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
