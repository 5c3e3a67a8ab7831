"""``python -m fmu_build lti``: a plant of one's own, against scipy's
zero-order hold, in other importers, and learned on by pyilc."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from lxml import etree
from scipy.signal import cont2discrete, dlsim

from conftest import import_ecospy
from fmu_build.builder import build_all
from fmu_driver import libcosim_outputs
from fmu_build.lti import LtiSpecError, lti_spec, read_spec
from pyilc.experiment.config import for_law
from pyilc.run.runner import learn

ROOT = Path(__file__).parent.parent
H = 0.01
SPEC = """
name = "Mimo"
inputs = [{ name = "u1", unit = "N" }, { name = "u2", unit = "V" }]
outputs = [{ name = "y1", unit = "m" }, { name = "y2", unit = "m/s" }]
parameters = [{ name = "a", value = 2.5, unit = "1/s", min = 0.0 }]
A = [[0.0, 1.0, 0.0], [-4.0, "-a", 0.3], [0.5, 0.0, -1.2]]
B = [[0.0, 0.1], [1.0, 0.0], [0.2, -0.7]]
C = [[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]]
D = [[0.0, 0.0], [0.25, 0.0]]
[units]
"1/s" = { s = -1 }
"""


def simulate(path: Path, u: np.ndarray, parameters: dict | None = None) -> np.ndarray:
    """Outputs at t_k = k H for inputs u[k] set at t_k and held over the step (N+1 samples)."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmi3 = md.fmiVersion.startswith("3")
    common = dict(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="lti")
    fmu = FMU3Slave(**common) if fmi3 else FMU2Slave(**common)
    fmu.instantiate()
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    set_real, get_real = (fmu.setFloat64, fmu.getFloat64) if fmi3 else (fmu.setReal, fmu.getReal)
    for name, value in (parameters or {}).items():
        set_real([vr[name]], [value])
    fmu.exitInitializationMode()
    ys = []
    for k in range(len(u)):
        set_real([vr["u1"], vr["u2"]], list(u[k]))
        ys.append(get_real([vr["y1"], vr["y2"]]))  # y = C x + D u: the input just set shows at once
        if k < len(u) - 1:
            fmu.doStep(k * H, H)
    fmu.terminate()
    fmu.freeInstance()
    return np.array(ys)


@pytest.fixture(scope="module")
def mimo(tmp_path_factory):
    out = tmp_path_factory.mktemp("lti")
    (out / "mimo.toml").write_text(SPEC)
    system = read_spec(out / "mimo.toml")
    built = {b.fmi_version: b.path for b in build_all(lti_spec(system, out / "work"), out)}
    return system, built


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("a", [None, 0.7])
def test_the_fmu_is_scipys_zero_order_hold(mimo, version, a):
    system, built = mimo
    A, B, C, D = system.matrices()
    if a is not None:
        A[1, 1] = -a  # the parameter's entry
    u = np.random.default_rng(3).standard_normal((400, 2))
    ad, bd, cd, dd, _ = cont2discrete((A, B, C, D), H, method="zoh")
    _, expected, _ = dlsim((ad, bd, cd, dd, H), u)
    got = simulate(built[version], u, None if a is None else {"a": a})
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert np.abs(expected).max() > 0.1


def test_direct_feedthrough_is_declared_where_d_is_not_zero(mimo):
    _, built = mimo
    with zipfile.ZipFile(built[3]) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    names = {v.get("valueReference"): v.get("name") for v in root.find("ModelVariables")}
    dependencies = {names[o.get("valueReference")]: [names[r] for r in o.get("dependencies").split()]
                    for o in root.findall("ModelStructure/Output")}
    assert dependencies == {"y1": [], "y2": ["u1"]}
    assert validate_fmu(str(built[2])) == [] and validate_fmu(str(built[3])) == []


@pytest.fixture(scope="module")
def two_mass(tmp_path_factory):
    out = tmp_path_factory.mktemp("two_mass")
    spec = ROOT / "fmu_build" / "example_plants" / "two_mass.toml"  # the example plant two-mass
    proc = subprocess.run([sys.executable, "-m", "fmu_build", "lti", str(spec), "--out", str(out)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return {v: out / f"fmi{v}" / "TwoMass.fmu" for v in (2, 3)}


def pulse_response_fmpy(fmu: Path, steps: int) -> np.ndarray:
    from fmpy import simulate_fmu
    times = np.arange(steps + 1) * 1e-3
    signal = np.array(list(zip(times, np.where(np.arange(steps + 1) < 50, 1.0, 0.0))),
                      dtype=[("time", float), ("F", float)])
    result = simulate_fmu(str(fmu), stop_time=steps * 1e-3, step_size=1e-3, input=signal, output=["x2"])
    return result["x2"]


def test_ecos_and_libcosim_run_the_built_plant_as_fmpy_does(two_mass):
    ecospy = import_ecospy()
    EcosSimulation, EcosSimulationStructure = ecospy.EcosSimulation, ecospy.EcosSimulationStructure
    steps = 800
    expected = pulse_response_fmpy(two_mass[2], steps)
    assert np.abs(expected).max() > 1e-3
    for version in (2, 3):
        structure = EcosSimulationStructure()
        structure.add_model("plant", str(two_mass[version]))
        sim = EcosSimulation(structure=structure, step_size=1e-3)
        sim.init()
        x2 = [sim.get_real("plant::x2")]
        for k in range(steps):
            sim.set_real("plant::F", 1.0 if k < 50 else 0.0)
            sim.step()
            x2.append(sim.get_real("plant::x2"))
        sim.terminate()
        sim.free()
        np.testing.assert_allclose(x2, expected, rtol=0, atol=1e-12, err_msg=f"ecos, FMI {version}")
    x2 = libcosim_outputs(two_mass[2], "F", np.where(np.arange(steps) < 50, 1.0, 0.0), "x2")
    np.testing.assert_allclose(x2, expected[1:], rtol=0, atol=1e-12)  # its observer reads after each step


@pytest.mark.parametrize("law", ["norm-optimal", "gradient-cg"])
def test_pyilc_learns_on_the_built_plant(two_mass, law):
    data = {"trials": 8, "plant": {"fmu": str(two_mass[2]), "inputs": ["F"], "outputs": ["x2"], "record": ["x1"],
                                   "disturbance": "", "stop_time": 4.0},
            "reference": {"kind": "smooth-sine", "amplitude": 0.05, "period": 4.0}}
    rms = [o.size.rms_error for o in learn(for_law(data, law)).outcomes]
    assert rms[-1] < 0.05 * rms[0], rms


@pytest.mark.parametrize("change, message", [
    ("B = [[0.0, 0.1], [1.0, 0.0]]", r"B has shape \(2, 2\); expected \(3, 2\) for 3 states, 2 inputs and 2 outputs"),
    ('A = [[0.0, 1.0, 0.0], [-4.0, "-b", 0.3], [0.5, 0.0, -1.2]]', r"A\[1\]\[1\] = '-b' names no parameter"),
    ('outputs = [{ name = "y1", unit = "furlong" }, { name = "y2" }]', r"unit 'furlong' needs its SI exponents"),
    ('name = "my plant"', r"name 'my plant' must be a C identifier"),
    ("A = 5", r"A = 5 must be a matrix: a list of rows"),
    ('inputs = ["F"]', r"inputs = \['F'\] must be a list of tables"),
    ('inputs = [{ unit = "N" }, { name = "u2", unit = "V" }]', r"inputs\[0\] = \{'unit': 'N'\} has no name"),
    ("A = [[0.0, [1.0], 0.0], [-4.0, -2.0, 0.3], [0.5, 0.0, -1.2]]", r"A\[0\]\[1\] = \[1.0\] must be a number"),
    ("A = [[0.0, true, 0.0], [-4.0, -2.0, 0.3], [0.5, 0.0, -1.2]]", r"A\[0\]\[1\] = True must be a number"),
    ('outputs = [{ name = "time", unit = "m" }, { name = "y2" }]', r"outputs\[0\].name = 'time' is reserved"),
    ('outputs = [{ name = "y1", unit = "m\\"" }, { name = "y2" }]', r"outputs\[0\].unit = 'm\"' must be a unit name"),
    ('"1/s" = { s = -1.5 }', r"units.1/s = \{'s': -1.5\} must be a table of integer SI exponents"),
    ('"1/s" = { sec = -1 }', r"units.1/s: sec is not an SI base unit"),
    ("[experiment]\nstop_time = \"long\"", r"experiment.stop_time = 'long' must be a finite number"),
    ("[experiment]\nstop_time = inf", r"experiment.stop_time = inf must be a finite number"),
])
def test_a_bad_specification_is_refused_by_name(tmp_path, change, message):
    key = change.split(" = ")[0]
    lines = [change if line.startswith(key + " = ") else line for line in SPEC.splitlines()]
    if key.startswith("["):  # a table of its own, before [units]
        lines.insert(lines.index("[units]"), change)
    (tmp_path / "bad.toml").write_text("\n".join(lines))
    with pytest.raises(LtiSpecError, match=message):
        lti_spec(read_spec(tmp_path / "bad.toml"), tmp_path / "work")
    proc = subprocess.run([sys.executable, "-m", "fmu_build", "lti", str(tmp_path / "bad.toml"), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "error:" in proc.stderr and not (tmp_path / "out").exists()
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0, proc.stderr


def test_a_3d_npz_array_and_an_out_file_are_refused(tmp_path):
    np.savez(tmp_path / "cube.npz", A=np.zeros((2, 2, 2)), B=np.zeros((2, 1)), C=np.zeros((1, 2)),
             inputs=np.array(["u"]), outputs=np.array(["y"]))
    (tmp_path / "spec.toml").write_text(SPEC)
    (tmp_path / "a_file").write_text("mine")
    for spec, out, message in ((tmp_path / "cube.npz", tmp_path / "out", "A is a 3-D array of float64"),
                               (tmp_path / "spec.toml", tmp_path / "a_file", "is a file, not a folder")):
        proc = subprocess.run([sys.executable, "-m", "fmu_build", "lti", str(spec), "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert (tmp_path / "a_file").read_text() == "mine" and not (tmp_path / "out").exists()


def test_too_many_states_for_the_matrix_exponential_are_refused(tmp_path):
    n = 24
    zeros = [[0.0] * n for _ in range(n)]
    from fmu_build.lti import LtiSystem
    with pytest.raises(LtiSpecError, match="24 states \\+ 1 inputs = 25: .* limited to 24"):
        LtiSystem("Big", [("u", "")], [("y", "")], zeros, [[1.0]] * n, [[1.0] * n])
