"""The master's FMI 2 hot path (FmuInstance.set_inputs / do_step / get_outputs: prebuilt
ctypes arguments, no per-call conversion) against fmpy's own calls on the same FMU, and its
error behaviour: every status above fmi2Warning raises a MasterError naming the component,
the FMI function and the time, with the FMU's log."""
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fltrack.master.errors import MasterError
from fltrack.master.fmi_log import FmiLogger
from fltrack.master.instances import FmuInstance
from fltrack.master.model_info import model_info_from_fmu

U = [12.0, 0.1, -0.2, 0.05, 0.3, -0.1, 0.2, 0.01, -0.02, 0.03]


def _instance(fmu):
    info = model_info_from_fmu(fmu)
    inst = FmuInstance("plant", fmu, info, extract(str(fmu)), FmiLogger(False))
    inst.instantiate()
    inst.setup(0.0, 1.0)
    ins = [n for n, v in info.variables.items() if v.causality == "input"]
    outs = [n for n, v in info.variables.items() if v.causality == "output"]
    inst.configure(ins, outs)
    inst.enter_init()
    inst.exit_init()
    return inst, info, ins, outs


def test_the_hot_path_gives_fmpys_numbers(compiled_plant_fmu):
    inst, info, ins, outs = _instance(compiled_plant_fmu)
    md = read_model_description(str(compiled_plant_fmu))
    ref = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(compiled_plant_fmu)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    ref.instantiate()
    ref.setupExperiment(startTime=0.0, stopTime=1.0)
    ref.enterInitializationMode()
    ref.exitInitializationMode()
    try:
        t = 0.0
        for k in range(20):
            u = [x * (1 + 0.01 * k) for x in U]
            inst.set_inputs(u, t)
            ref.setReal([info.variables[n].vr for n in ins], u)
            inst.do_step(t, 0.01)
            ref.doStep(t, 0.01)
            t = (k + 1) * 0.01
            y = list(inst.get_outputs(t))
            assert y == ref.getReal([info.variables[n].vr for n in outs])
        assert any(v != 0.0 for v in y)
    finally:
        inst.close()
        ref.terminate()
        ref.freeInstance()


def test_every_status_is_checked_and_named(compiled_plant_fmu):
    inst, _, ins, _ = _instance(compiled_plant_fmu)
    try:
        inst.do_step(0.0, 0.01)
        with pytest.raises(MasterError) as exc:
            inst.set_inputs([float("nan")] * len(ins), 0.01)
        text = str(exc.value)
        assert "component 'plant'" in text and "fmi2SetReal returned error at t = 0.01 s" in text
        assert "input 'thrust' = nan is not finite" in text
        with pytest.raises(MasterError) as exc:
            inst.do_step(0.5, 0.01)   # the FMU is at t = 0.01 s
        assert "fmi2DoStep returned error at t = 0.5 s" in str(exc.value)
        assert exc.value.component == "plant"
    finally:
        inst.close()


def test_direct_inputs_copy_what_gather_would_set(compiled_plant_fmu):
    from fltrack.master.exchange import gather
    from fltrack.master.instances import CoreInstance, core_for
    from fltrack.master.stepping import direct_inputs
    a, _, _, _ = _instance(compiled_plant_fmu)
    b, _, ins, _ = _instance(compiled_plant_fmu)
    try:
        a.set_inputs(U, 0.0)
        a.do_step(0.0, 0.01)
        outs = [a.get_outputs(0.01), b.get_outputs(0.0)]
        runs = [(0, 3, 7), (0, 0, 3), (0, 12, 15)]       # 4 + 3 + 3 = the 10 inputs of b
        copy = direct_inputs(b, runs, [a, b])
        copy(0.01)
        assert list(b._in_val) == gather(outs, runs) and any(b._in_val)
        core = CoreInstance("core", core_for("plant"), a.info)
        assert direct_inputs(b, runs, [core, b]) is None     # a source that is no FMU
        assert direct_inputs(b, [], [a, b]) is None
    finally:
        a.close()
        b.close()
