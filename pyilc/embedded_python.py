"""FMUs that run Python inside the process that imports them, and the one
rule pyilc keeps beside them.

An FMU made by PythonFMU loads a Python library of its own into the
importing process. Beside such an FMU, an extension module that pyilc's
process imports for the first time while the FMU is open, or after it was
open, has corrupted the heap (glibc's "corrupted double-linked list" at
exit, first seen with ``scipy.signal``); the same module imported before the
FMU opened, never. So:

- whatever a command will import while an FMU is open or after it, it
  imports before the FMU opens, through ``import_ahead`` (the set-up:
  the modules a law's registry entry names, ``LawEntry.imports``, and all of
  ``laws.registry.MODEL_IMPORTS`` beside an FMU that ``embeds_python``; the
  progress bar's library; the Q filter's scipy fallback; the
  identification's convolution in ``pyilc analyze``);
- the figures, which import matplotlib, are drawn after the FMU is closed.

Every one of those places names this module, so the work-around can be
found, and dropped, in one search.
"""

from __future__ import annotations

import importlib

EMBEDDING_GENERATORS = ("PythonFMU",)
"""How the ``generationTool`` of an FMU that runs Python inside the importing process starts."""


def embeds_python(generation_tool: str | None) -> bool:
    """Whether an FMU whose model description names ``generation_tool`` runs
    Python inside the importing process.

    Examples
    --------
    >>> embeds_python("PythonFMU 0.6.5"), embeds_python("pyilc fmu_build"), embeds_python(None)
    (True, False, False)
    """
    return (generation_tool or "").startswith(EMBEDDING_GENERATORS)


def import_ahead(*modules: str) -> None:
    """Import ``modules`` now, before an FMU opens, which the command will
    import while it is open or after (the rule above); a name
    ``module:NAME`` also loads that module's native module ``NAME``
    (``native.NativeModule``: the C it compiles once per machine)."""
    for name in modules:
        module, _, native = name.partition(":")
        imported = importlib.import_module(module)
        if native:
            getattr(imported, native).load()
