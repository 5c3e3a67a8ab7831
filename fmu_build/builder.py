"""Building FMUs: generate the XML and C from the model spec, compile, zip."""

from __future__ import annotations

import platform
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .codegen import generate_c_sources
from .compiler import compile_shared_library
from .model_description import fmi2_model_description, fmi3_build_description, fmi3_model_description
from .model_spec import ModelSpec
from .packaging import write_fmu

ENGINE_DIR = Path(__file__).parent / "c"
ENGINE_SOURCES = ("engine.c", "engine.h", "linalg.c", "linalg.h", "model.h")
ADAPTERS = {2: "fmi2_adapter.c", 3: "fmi3_adapter.c"}
FMI_VERSIONS = (2, 3)


class BuildError(RuntimeError):
    """The FMU could not be built (unsupported platform, bad option, ...)."""


def binary_folder(fmi_version: int) -> str:
    """Platform folder under ``binaries/`` for this machine."""
    machine = platform.machine().lower()
    system = platform.system().lower()
    if system != "linux" or machine not in ("x86_64", "amd64", "aarch64"):
        raise BuildError(f"building binaries on {system}/{machine} is not supported; "
                         "use `fmpy compile` with the sources inside the FMU")
    if fmi_version == 2:
        return "linux64" if machine in ("x86_64", "amd64") else "aarch64-linux"
    return "x86_64-linux" if machine in ("x86_64", "amd64") else "aarch64-linux"


@dataclass(frozen=True)
class BuiltFmu:
    path: Path
    fmi_version: int
    token: str


def instantiation_token(spec: ModelSpec) -> str:
    """The token (guid) of both FMUs of ``spec``: a hash of its interface and
    of every C file (engine, adapters, physics)."""
    return spec.token(tuple(ENGINE_DIR / n for n in ENGINE_SOURCES + tuple(ADAPTERS.values())))


def source_files(spec: ModelSpec, fmi_version: int, token: str) -> dict[str, bytes]:
    """Every C file that goes into ``sources/``, generated ones included."""
    static = [ENGINE_DIR / name for name in ENGINE_SOURCES] + [ENGINE_DIR / ADAPTERS[fmi_version]]
    files = {p.name: p.read_bytes() for p in static}
    files.update({p.name: Path(p).read_bytes() for p in spec.model_sources})
    files.update({name: text.encode() for name, text in generate_c_sources(spec, token).items()})
    return files


def build_fmu(spec: ModelSpec, fmi_version: int, output: Path) -> BuiltFmu:
    """Build one FMU.

    Parameters
    ----------
    spec : ModelSpec
    fmi_version : int
        2 or 3.
    output : Path
        The ``.fmu`` file to write.

    Returns
    -------
    BuiltFmu
    """
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"fmi_version = {fmi_version!r} is not one of {FMI_VERSIONS}")
    token = instantiation_token(spec)
    sources = source_files(spec, fmi_version, token)
    c_files = sorted(name for name in sources if name.endswith(".c"))

    with tempfile.TemporaryDirectory(prefix="fmu_build_") as tmp:
        src_dir = Path(tmp) / "sources"
        src_dir.mkdir()
        for name, content in sources.items():
            (src_dir / name).write_bytes(content)
        library = Path(tmp) / f"{spec.model_identifier}.so"
        compile_shared_library(src_dir, c_files, library)
        binary = library.read_bytes()

    files = {f"sources/{name}": content for name, content in sources.items()}
    files[f"binaries/{binary_folder(fmi_version)}/{spec.model_identifier}.so"] = binary
    files["documentation/index.html"] = Path(spec.documentation).read_bytes()
    if fmi_version == 2:
        files["modelDescription.xml"] = fmi2_model_description(spec, token, c_files)
    else:
        files["modelDescription.xml"] = fmi3_model_description(spec, token)
        files["sources/buildDescription.xml"] = fmi3_build_description(spec, c_files)
    write_fmu(files, output)
    return BuiltFmu(output, fmi_version, token)


def build_all(spec: ModelSpec, out_dir: Path, versions: tuple[int, ...] = FMI_VERSIONS) -> list[BuiltFmu]:
    """Build ``out_dir/fmi{2,3}/<model>.fmu``."""
    return [build_fmu(spec, v, Path(out_dir) / f"fmi{v}" / f"{spec.model_identifier}.fmu") for v in versions]
