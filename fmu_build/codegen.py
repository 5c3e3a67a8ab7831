"""C code generated from the variable description: ``variables.h`` (value
references, storage indices, token) and ``variables.c`` (the variable table
the engine checks every set against)."""

from __future__ import annotations

import re
from pathlib import Path

import jinja2

from .model_description import TIME_VALUE_REFERENCE
from .model_spec import ModelSpec

TEMPLATES = Path(__file__).parent / "templates"


def _c_enum(value) -> str:
    """``calculatedParameter`` -> ``CALCULATED_PARAMETER``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", value.value).upper()


def _c_double(value: float | int | None, missing: str = "0.0") -> str:
    if value is None:
        return missing
    return repr(float(value))


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    env.globals.update(c_enum=_c_enum, c_double=_c_double)
    return env


def generate_c_sources(spec: ModelSpec, token: str) -> dict[str, str]:
    """Return ``{"variables.h": text, "variables.c": text}`` for the model."""
    env = _environment()
    return {name: env.get_template(name + ".j2").render(spec=spec, token=token, time_vr=TIME_VALUE_REFERENCE)
            for name in ("variables.h", "variables.c")}
