"""The builder is general: a PD controller FMU built by it closes the loop
around the arm in an SSP archive (run by fmpy's SSP support) and an OSP
system structure (run by libcosim); both equal a plain master loop."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv
from fmpy.validation import validate_fmu

from fmu_build.builder import build_all
from fmu_build.pd_controller import PD_CONTROLLER
from fmu_build.system_files import table1_parameters, write_osp, write_ssp
from fmu_driver import Driver

STOP, H = 3.0, 1e-3


@pytest.fixture(scope="module")
def systems(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("systems")
    controllers = {b.fmi_version: b.path for b in build_all(PD_CONTROLLER, out)}
    ssp = write_ssp(out / "FlexibleArm.ssp", fmus[2], controllers[2], PD_CONTROLLER)
    osp = write_osp(out / "osp", fmus[2], controllers[2], PD_CONTROLLER)
    return {"controllers": controllers, "ssp": ssp, "osp": osp}


def master_loop(arm_fmu, controller_fmu, steps: int) -> np.ndarray:
    """The reference: both FMUs stepped together, each reading the other's
    outputs of the previous step (as fmpy's SSP loop and libcosim do)."""
    with Driver(arm_fmu) as a, Driver(controller_fmu) as c:
        arm, ctl = a.instance("arm"), c.instance("controller")
        a.initialize(arm, **table1_parameters())
        c.initialize(ctl)
        tau, tip, out = 0.0, 0.0, []
        for k in range(steps):
            a.set(arm, tau=tau)
            c.set(ctl, angle=tip)
            arm.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            ctl.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            tip, = a.get(arm, "tip_angle")
            tau, = c.get(ctl, "tau")
            out.append(tip)
        arm.freeInstance()
        ctl.freeInstance()
    return np.array(out)


def test_controller_fmus_validate(systems):
    for path in systems["controllers"].values():
        assert validate_fmu(str(path)) == []


def test_ssp_is_schema_valid_and_carries_table1(systems):
    ssd = read_ssd(str(systems["ssp"]))  # validates against the SSP schema
    assert {c.name for c in ssd.system.elements} == {"arm", "controller"}
    parameters = {p.name: float(p.value) for p in read_ssv(str(systems["ssp"]), resource="resources/Table1.ssv").parameters}
    assert parameters["arm.L"] == 0.48 and parameters["arm.J_tip"] == 0.021 and parameters["arm.E"] == 7e10


def test_ssp_runs_in_fmpy_and_equals_the_master_loop(fmus, systems):
    parameter_set = read_ssv(str(systems["ssp"]), resource="resources/Table1.ssv")
    result = simulate_ssp(str(systems["ssp"]), stop_time=STOP, step_size=H, parameter_set=parameter_set)
    expected = master_loop(fmus[2], systems["controllers"][2], len(result))
    np.testing.assert_allclose(result["arm.tip_angle"], expected, rtol=0, atol=1e-12)
    assert np.abs(expected).max() > 0.3  # the loop moved the arm


def test_osp_runs_in_libcosim_and_equals_the_master_loop(fmus, systems):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    execution = CosimExecution.from_osp_config_file(str(systems["osp"].parent))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    arm = execution.slave_index_from_instance_name("arm")
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus[2])).modelVariables}
    steps = int(round(STOP / H))
    tips = []
    for _ in range(steps):
        assert execution.step()
        tips.append(observer.last_real_values(arm, [vr["tip_angle"]])[0])
    np.testing.assert_allclose(tips, master_loop(fmus[2], systems["controllers"][2], steps), rtol=0, atol=1e-9)


def test_the_ssp_carries_the_annotation_omsimulator_reads_its_system_type_from(systems):
    """OMSimulator refuses a system without its vendor annotation
    ([NewSystem] internal error); the SSD stays schema-valid for fmpy."""
    import zipfile

    from lxml import etree
    with zipfile.ZipFile(systems["ssp"]) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    oms = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon", "oms": oms}
    master = root.findall("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/oms:Annotations/"
                          "oms:SimulationInformation/oms:FixedStepMaster", ns)
    assert len(master) == 1
    assert dict(master[0].attrib) == {"description": "oms-ma", "stepSize": "0.001", "absoluteTolerance": "1e-4",
                                      "relativeTolerance": "1e-4"}
    assert read_ssd(str(systems["ssp"])).system.name == "FlexibleArmPD"  # fmpy validates it against the schema
