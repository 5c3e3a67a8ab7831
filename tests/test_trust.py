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

from fmu_build.compiler import find_compiler
from pyilc.cli import main
from pyilc.errors import PlantError
from pyilc.plant import FmuPlant, PlantOptions, read_fmu_description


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
    for opener in (lambda: FmuPlant(hostile, PlantOptions(step_size=0.01, stop_time=0.1)),
                   lambda: read_fmu_description(hostile)):
        with pytest.raises(PlantError, match="not a plain file name"):
            opener()
    assert main(["run", "--fmu", str(hostile), "--trials", "2", "--quiet", "--out", str(tmp_path / "run")]) == 2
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
