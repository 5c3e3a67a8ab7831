"""Compiling an FMU's C sources into its shared library with the system C
compiler, against the FMI headers that ship in the fmpy wheel."""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import fmpy

STRICT_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
                "-Wall", "-Wextra", "-Wpedantic", "-Werror")


class CompileError(RuntimeError):
    """The C compiler failed; the message holds its output."""


_GUARD = 'trap "kill -KILL 0" HUP INT TERM; "$@" & wait $!'
"""The shell that runs the compiler in a process group of its own: told that its parent died (SIGTERM, below), it
kills the whole group, the compiler's own children (cc1, as, ld) included."""
_PR_SET_PDEATHSIG = 1
_PRCTL = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None


def _guarded_by_parent(parent: int):
    """What the guard runs before the shell: SIGTERM to it when ``parent`` dies (Linux's PR_SET_PDEATHSIG), and
    an exit at once if it has died already."""
    def set_up() -> None:
        if _PRCTL is not None:
            _PRCTL(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)
    return set_up


def run_in_own_group(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """Run ``command`` (the C compiler) in ``cwd``, its output captured, in
    a process group of its own that ends with this process: an exception
    here (Ctrl-C included) kills the group, and so does this process's
    death, even by kill -9 (on Linux; elsewhere the group is killed on an
    exception only). No compiler is left running as an orphan."""
    guard = ["/bin/sh", "-c", _GUARD, "sh", *command] if os.name == "posix" else command
    proc = subprocess.Popen(guard, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            process_group=0 if os.name == "posix" else None,
                            preexec_fn=_guarded_by_parent(os.getpid()) if os.name == "posix" else None)
    try:
        out, err = proc.communicate()
    except BaseException:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL) if os.name == "posix" else proc.kill()
        proc.wait()
        raise
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


def fmi_headers_dir() -> Path:
    """Folder of the FMI 2 and FMI 3 headers inside the installed fmpy."""
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").exists() or not (path / "fmi3Functions.h").exists():
        raise CompileError(f"the FMI headers are missing from fmpy's c-code folder {path}")
    return path


def find_compiler() -> str:
    """The C compiler: ``$CC`` or the first of cc, gcc, clang on PATH."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    raise CompileError("no C compiler found: install gcc (apt-get install gcc) or set CC")


def compile_shared_library(source_dir: Path, sources: list[str], output: Path,
                           extra_flags: tuple[str, ...] = ()) -> None:
    """Compile ``sources`` (names relative to ``source_dir``) into ``output``.

    The compiler runs inside ``source_dir`` with relative file names, so the
    binary does not depend on where the build happens (reproducible FMUs).

    Raises
    ------
    CompileError
        With the compiler's messages when compilation fails.
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    command = [find_compiler(), *STRICT_FLAGS, *extra_flags, "-I.", f"-I{fmi_headers_dir()}",
               "-o", str(output.resolve()), *sources, "-lm"]
    result = run_in_own_group(command, source_dir)
    if result.returncode != 0:
        raise CompileError(f"{' '.join(command)}\nfailed with:\n{result.stdout}{result.stderr}")
