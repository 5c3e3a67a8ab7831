"""The project stands alone: no file of it refers to files outside it (the
workplace's shared folder a clone does not have)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).parent.parent
OUTSIDE = re.compile(r"\.\./shared\b|\bshared/(design|style|tools|paper)")


def project_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode == 0 and listed.stdout.strip():
        return [ROOT / name for name in listed.stdout.splitlines()]
    skip = {".venv", "build", "out", ".git", "__pycache__"}
    return [p for p in ROOT.rglob("*") if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]


def test_no_file_refers_to_the_shared_folder_outside_the_project():
    found = []
    for path in project_files():
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue  # binary files (FMUs, pictures, reference outputs in binary form)
        if path.resolve() == Path(__file__).resolve():
            continue  # this test names the pattern it looks for
        found += [f"{path.relative_to(ROOT)}:{n}" for n, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert not found, f"references to files outside the project: {found[:20]}"
