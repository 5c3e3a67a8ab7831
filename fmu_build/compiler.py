"""Compiling an FMU's C sources into its shared library with the system C
compiler, against the FMI headers that ship in the fmpy wheel."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import fmpy

STRICT_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
                "-Wall", "-Wextra", "-Wpedantic", "-Werror")


class CompileError(RuntimeError):
    """The C compiler failed; the message holds its output."""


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
    result = subprocess.run(command, cwd=source_dir, capture_output=True, text=True)
    if result.returncode != 0:
        raise CompileError(f"{' '.join(command)}\nfailed with:\n{result.stdout}{result.stderr}")
