"""Small C modules pyilc compiles for itself: built with cffi (API mode) and
the system C compiler the FMU builder needs anyway, once per machine, into a
cache folder (``$PYILC_CACHE`` or ``~/.cache/pyilc``) keyed by the hash of
the C source and the Python version. A module that cannot be built here (no
compiler, no cffi) is None, with the reason kept; its users fall back to
their Python path, but for the reader of a learner's store, whose format
only the learner's C writes, which says what is missing.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType


def cache_folder() -> Path:
    """Where pyilc keeps what it builds or designs once per machine."""
    return Path(os.environ.get("PYILC_CACHE", Path.home() / ".cache" / "pyilc"))


class NativeModule:
    """One C module, built on first ``load()``.

    Parameters
    ----------
    prefix : str
        The start of the module's name (``_pyilc_...``); the source's hash
        completes it.
    declarations : str
        The C declarations cffi exposes (``ffi.cdef``).
    source : str
        The C source defining them (compiled with ``-O2 -std=c99``, linked
        with libm).
    headers : tuple of Path
        Headers the source includes by name (``ilc_kernels``' kernels): their
        folders are the include folders, and their text is part of the hash.
    """

    def __init__(self, prefix: str, declarations: str, source: str, headers: tuple[Path, ...] = ()):
        self.prefix, self.declarations, self.source = prefix, declarations, source
        self.headers = tuple(Path(h) for h in headers)
        self._lock = threading.Lock()
        self._module: ModuleType | None = None
        self._error: str | None = None

    def load(self) -> ModuleType | None:
        """The compiled module (its ``lib`` and ``ffi``), built the first time
        on this machine; None, with the reason in ``error``, when it cannot be
        built here."""
        with self._lock:
            if self._module is not None or self._error is not None:
                return self._module
            try:
                included = "".join(h.read_text() for h in self.headers)
            except OSError as exc:
                self._error = f"{type(exc).__name__}: {exc}"
                return None
            digest = hashlib.sha256((self.declarations + self.source + included + sys.version).encode()).hexdigest()[:16]
            name = f"{self.prefix}_{digest}"
            folder = cache_folder() / name
            try:
                built = folder / f"{name}.so"
                if not built.exists():  # built in a folder of its own, then renamed: processes may race here
                    import cffi
                    ffi = cffi.FFI()
                    ffi.cdef(self.declarations)
                    ffi.set_source(name, self.declarations + self.source, extra_compile_args=["-O2", "-std=c99"],
                                   libraries=["m"], include_dirs=sorted({str(h.parent) for h in self.headers}))
                    folder.mkdir(parents=True, exist_ok=True)
                    with tempfile.TemporaryDirectory(dir=folder) as scratch:
                        os.replace(ffi.compile(tmpdir=scratch, verbose=False), built)
                spec = importlib.util.spec_from_file_location(name, built)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
                self._module = module
            except Exception as exc:  # no compiler, no cffi: the caller falls back to Python
                self._error = f"{type(exc).__name__}: {exc}"
            return self._module

    @property
    def error(self) -> str | None:
        """Why the module could not be built (None if it was, or was not tried)."""
        return self._error
