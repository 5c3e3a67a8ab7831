"""C code generated from the variable description: ``variables.h`` (value
references, storage indices, token) and ``variables.c`` (the variable table
the engine checks every set against)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import jinja2

from .model_description import TIME_VALUE_REFERENCE
from .model_spec import ModelSpec

TEMPLATES = Path(__file__).parent / "templates"

MAX_TABLE_NUMBERS = 4_000_000
"""The most numbers the C tables generated for one FMU may hold. The
compiler's cost grows with them: gcc -O2 took 0.33 GB and 4.5 s for a
table of 1e6 numbers and 0.75 GB and 16 s for 3e6 (measured), so this
limit keeps a build near 1 GB and half a minute."""
COMPILER_BYTES_PER_NUMBER = 250
COMPILER_SECONDS_PER_NUMBER = 5e-6


def table_size_problem(numbers: int, what: str) -> str:
    """Why C tables of ``numbers`` numbers (``what`` says which) are too
    large to compile, with the compiler's estimated memory and time; ""
    when they fit ``MAX_TABLE_NUMBERS``."""
    if numbers <= MAX_TABLE_NUMBERS:
        return ""
    return (f"{what} would compile {numbers:,} numbers into the FMU's C tables, more than the "
            f"{MAX_TABLE_NUMBERS:,} pyilc gives the C compiler (these would take it about "
            f"{numbers * COMPILER_BYTES_PER_NUMBER / 1e9:.1f} GB and {numbers * COMPILER_SECONDS_PER_NUMBER / 60:.0f} "
            f"min; measured with gcc -O2: {COMPILER_BYTES_PER_NUMBER} bytes and "
            f"{COMPILER_SECONDS_PER_NUMBER * 1e6:g} us a number)")


def _c_enum(value) -> str:
    """``calculatedParameter`` -> ``CALCULATED_PARAMETER``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", value.value).upper()


def _c_double(value: float | int | None, missing: str = "0.0") -> str:
    if value is None:
        return missing
    return repr(float(value))


def c_string(value: str) -> str:
    """A C string literal of ``value`` (UTF-8; quotes, backslashes and
    control characters escaped as octal)."""
    out = []
    for byte in value.encode():
        char = chr(byte)
        out.append(f"\\{byte:03o}" if byte < 32 or byte >= 127 or char in '"\\?' else char)
    return '"' + "".join(out) + '"'


def c_number(x: float) -> str:
    """A C double literal of ``x`` that reads back exactly (``HUGE_VAL`` for infinities)."""
    return repr(float(x)) if math.isfinite(x) else ("HUGE_VAL" if x > 0 else "-HUGE_VAL")


def c_rows(table) -> str:
    """The rows of a 2-D table as the initialiser lines of a C array of arrays."""
    return ",\n".join("    {" + ", ".join(c_number(x) for x in row) + "}" for row in table)


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    env.globals.update(c_enum=_c_enum, c_double=_c_double, c_string=c_string)
    return env


def generate_c_sources(spec: ModelSpec, token: str) -> dict[str, str]:
    """Return ``{"variables.h": text, "variables.c": text}`` for the model."""
    env = _environment()
    return {name: env.get_template(name + ".j2").render(spec=spec, token=token, time_vr=TIME_VALUE_REFERENCE)
            for name in ("variables.h", "variables.c")}
