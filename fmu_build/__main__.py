"""Command line: ``python -m fmu_build [--out DIR] [--fmi-version {2,3}] ...`` (the arm, the PD
controller and their system files) and ``python -m fmu_build lti SPEC [--out DIR]`` (a plant of
your own)."""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

from .builder import FMI_VERSIONS, BuildError, build_all
from .compiler import CompileError
from .flexible_arm import FLEXIBLE_ARM, N_MODES_MAX
from .pd_controller import PD_CONTROLLER
from .system_files import write_osp, write_ssp
from .variables import VariableSpecError


def lti_main(argv: list[str]) -> int:
    """``python -m fmu_build lti SPEC [--out DIR] [--fmi-version V]``."""
    from fmpy.validation import validate_fmu

    from .lti import LtiSpecError, lti_spec, read_spec
    parser = argparse.ArgumentParser(
        prog="python -m fmu_build lti",
        description="Build a continuous LTI plant (x' = A x + B u, y = C x + D u; a TOML or npz specification) "
                    "into OUT/fmi2/<name>.fmu and OUT/fmi3/<name>.fmu, stepped by the exact zero-order hold.")
    parser.add_argument("spec", type=Path, help="the specification (.toml or .npz)")
    parser.add_argument("--out", type=Path, default=Path("build/lti"), help="output folder (default: %(default)s)")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, action="append",
                        help="FMI version to build; repeat for several (default: both)")
    args = parser.parse_args(argv)
    try:
        if args.out.exists() and not args.out.is_dir():
            raise LtiSpecError(f"--out {args.out} is a file, not a folder")
        system = read_spec(args.spec)
        versions = tuple(args.fmi_version) if args.fmi_version else FMI_VERSIONS
        with tempfile.TemporaryDirectory(prefix="fmu_build_lti_") as tmp:
            spec = lti_spec(system, Path(tmp) / "model")
            built = build_all(spec, Path(tmp) / "out", versions)
            for fmu in built:  # an FMU fmpy's validation finds fault with is not written
                problems = validate_fmu(str(fmu.path))
                if problems:
                    raise LtiSpecError(f"the FMI {fmu.fmi_version}.0 FMU built from {args.spec} is not valid: "
                                       + "; ".join(p.strip() for p in problems[:3]))
            for fmu in built:
                target = args.out / fmu.path.relative_to(Path(tmp) / "out")
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(fmu.path, target)
                print(f"wrote {target} (FMI {fmu.fmi_version}.0, token {fmu.token})")
    except (LtiSpecError, BuildError, CompileError, VariableSpecError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["lti"]:
        return lti_main(argv[1:])
    parser = argparse.ArgumentParser(
        prog="python -m fmu_build",
        description="Build the flexible-arm FMUs (FMI 2.0 and FMI 3.0 Co-Simulation, "
                    "native binary plus C sources) into OUT/fmi2/ and OUT/fmi3/, the PD controller "
                    "FMUs beside them, and (with FMI 2) the system files OUT/FlexibleArm.ssp and "
                    "OUT/osp/OspSystemStructure.xml that connect the two in a loop.")
    parser.add_argument("--out", type=Path, default=Path("build"),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, action="append",
                        help="FMI version to build; repeat for several (default: both)")
    parser.add_argument("--n-modes", type=int, default=None,
                        help=f"default number of elastic modes, 1 to {N_MODES_MAX} "
                             "(start value of n_modes; default: 3)")
    args = parser.parse_args(argv)

    spec = FLEXIBLE_ARM
    try:
        if args.n_modes is not None:
            variables = tuple(dataclasses.replace(v, start=args.n_modes) if v.name == "n_modes" else v
                              for v in spec.variables)
            spec = dataclasses.replace(spec, variables=variables)
        versions = tuple(args.fmi_version) if args.fmi_version else FMI_VERSIONS
        arms = {b.fmi_version: b for b in build_all(spec, args.out, versions)}
        controllers = {b.fmi_version: b for b in build_all(PD_CONTROLLER, args.out, versions)}
        for built in [*arms.values(), *controllers.values()]:
            print(f"wrote {built.path} (FMI {built.fmi_version}.0, token {built.token})")
        if 2 in arms:  # the SSP and OSP tools load FMI 2 FMUs
            ssp = write_ssp(args.out / "FlexibleArm.ssp", arms[2].path, controllers[2].path, PD_CONTROLLER)
            osp = write_osp(args.out / "osp", arms[2].path, controllers[2].path, PD_CONTROLLER)
            print(f"wrote {ssp} and {osp}")
    except (BuildError, CompileError, VariableSpecError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
