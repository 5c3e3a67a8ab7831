"""The versions of the packages pyilc's numbers come from, read without
importing what a run does not otherwise need."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path


def scipy_version() -> str:
    """The installed scipy's version, read from its ``version.py``:
    importing scipy to read it took 7.5 ms of a PD-family run, which filters
    and learns without scipy; from the package itself where that file does
    not say."""
    spec = importlib.util.find_spec("scipy")
    if spec is not None and spec.origin:
        try:
            found = re.search(r'^version\s*(?::\s*str\s*)?=\s*[\'"]([^\'"]+)[\'"]',
                              (Path(spec.origin).parent / "version.py").read_text(), re.MULTILINE)
        except OSError:
            found = None
        if found:
            return found.group(1)
    import scipy  # the package alone
    return scipy.__version__
