"""Session fixtures: each FMU is built once per test session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "examples"))  # fmpy_master, the co-simulation master

from fmu_build.builder import build_all  # noqa: E402
from fmu_build.flexible_arm import FLEXIBLE_ARM  # noqa: E402


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with fmi2/FlexibleArm.fmu and fmi3/FlexibleArm.fmu, built once."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(FLEXIBLE_ARM, out)
    return out


@pytest.fixture(scope="session")
def fmus(fmu_dir) -> dict[int, Path]:
    return {v: fmu_dir / f"fmi{v}" / "FlexibleArm.fmu" for v in (2, 3)}


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmu(request, fmus) -> Path:
    """Each test using this runs once per FMI version."""
    return fmus[request.param]


@pytest.fixture(scope="session")
def foreign_fmus(tmp_path_factory) -> dict[str, Path]:
    """FMUs that are not ours, built once per session with pythonfmu:
    ``msd`` (mass-spring-damper, input F, outputs x and v), ``tanks``
    (two inputs q1, q2, two outputs h1, h2) and ``valve`` (a nonlinear
    valve: current i and supply pressure p_supply in, spool x and flow q out)."""
    import subprocess
    out = tmp_path_factory.mktemp("foreign")
    plants = Path(__file__).parent.parent / "examples" / "plants"
    for script in ("mass_spring_damper.py", "coupled_tanks.py", "valve_actuator.py"):
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(plants / script), "--dest", str(out)],
                       check=True, capture_output=True)
    return {"msd": out / "MassSpringDamper.fmu", "tanks": out / "CoupledTanks.fmu", "valve": out / "ValveActuator.fmu"}


def import_ecospy():
    """ecospy, the ecos importer's Python package; the calling test is skipped, with the reason, where it cannot be
    loaded (its library needs Debian's libtbb12, which .ci/run installs and `make` does not)."""
    try:
        import ecospy
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecos cannot be loaded here ({exc}): it needs Debian's libtbb12 (apt-get install libtbb12; "
                    ".ci/run installs it)")
    return ecospy
