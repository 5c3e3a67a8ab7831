"""Reproducible FMU archives: same files in, byte-identical zip out."""

from __future__ import annotations

import zipfile
from pathlib import Path

FIXED_DATE = (1980, 1, 1, 0, 0, 0)


def write_fmu(files: dict[str, bytes], output: Path) -> None:
    """Write ``files`` (archive name to content) into the zip ``output``.

    Entries are sorted, timestamps fixed at 1980-01-01 and permissions fixed,
    so the archive depends only on the names and contents.
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_suffix(output.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w") as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            info.create_system = 3  # unix, so the permissions are read back
            zf.writestr(info, files[name], compresslevel=9)
    tmp.replace(output)
