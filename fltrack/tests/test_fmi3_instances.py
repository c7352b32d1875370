"""The FMI 3.0 FMUs, continued from test_fmi3.py: independence of instances, FMU state, many
instantiations in one process, a clean exit, and the binary patch of pythonfmu3's binary."""
import math
import subprocess
import sys
import zipfile

import pytest
from fmpy import simulate_fmu

from fltrack.blocks import NAMES
from fltrack.blocks import block as block_of
from fltrack.build.fmi3 import pythonfmu3_binaries
from fltrack.build.elf_patch import (ElfPatchError, _symbol_offset, is_patched3,
                                     patch_pythonfmu3_binary)
from fltrack.testing import VALGRIND_MISSING, exit_errors_under_valgrind
from fltrack.testing import Inst3
from fltrack.testing import quiet as _quiet

ORIGINAL3 = pythonfmu3_binaries()["x86_64-linux"].read_bytes()


# ---------------------------------------------------------------------- instances and state


@pytest.mark.parametrize("block", NAMES)
def test_instances_are_independent(fmus3, block):
    name, a, b = block_of(block).probe["parameter"]

    def run_cs(values, interleave=True):
        insts = {k: Inst3(fmus3[block], f"{block}_cs_{k}") for k in values}
        for k, inst in insts.items():
            inst.init({name: values[k]})
        res = {k: [] for k in insts}
        for _ in range(30):
            for k, inst in insts.items():
                inst.step(0.02)
                res[k].append(inst.get(block_of(block).probe["output"])[0])
        for inst in insts.values():
            inst.free()
        return res

    together = run_cs({"A": a, "B": b})
    assert together["A"] == run_cs({"A": a})["A"] and together["B"] == run_cs({"B": b})["B"]
    assert together["A"] != together["B"]
    # Model Exchange: states, time and inputs are per instance
    m1, m2 = Inst3(fmus3[block], f"{block}_me_1", me=True), Inst3(fmus3[block], f"{block}_me_2", me=True)
    m1.init({name: a})
    m2.init({name: b})
    d1, y1 = m1.dx(), m1.get(block_of(block).probe["output"])
    m2.fmu.setTime(0.3)
    m2.set_x([v + 0.01 for v in m2.x()])
    m2.dx()
    assert m1.dx() == d1 and m1.get(block_of(block).probe["output"]) == y1
    m1.free()
    m2.free()


@pytest.mark.parametrize("block", NAMES)
def test_fmu_state_replay_is_bit_identical(fmus3, block):
    start = block_of(block).probe["state_start"]
    inst = Inst3(fmus3[block], f"{block}_state")
    inst.init(start)
    outs = [v.name for v in inst.md.modelVariables if v.causality == "output"]
    for _ in range(10):
        inst.step(0.01)
    state, t_saved = inst.fmu.getFMUState(), inst.t

    def replay(from_state=None):
        if from_state is not None:
            inst.fmu.setFMUState(from_state)
            inst.t = t_saved
        values = []
        for _ in range(20):
            inst.step(0.01)
            values.append(inst.get(*outs))
        return values

    first = replay()
    assert replay(state) == first
    assert replay(inst.fmu.deserializeFMUState(inst.fmu.serializeFMUState(state))) == first
    inst.fmu.freeFMUState(state)
    inst.free()
    # Model Exchange: time, states, inputs and derivatives come back
    me = Inst3(fmus3[block], f"{block}_me_state", me=True)
    me.init({k: v for k, v in start.items() if me.vars[k].causality == "parameter"})
    me.fmu.setTime(0.2)
    me.set_x([v * 1.001 for v in me.x()])
    saved = (me.x(), me.dx(), me.get(*outs, "time"))
    blob = me.fmu.serializeFMUState(me.fmu.getFMUState())
    me.fmu.setTime(0.7)
    me.set_x([v + 0.5 for v in me.x()])
    me.dx()
    me.fmu.setFMUState(me.fmu.deserializeFMUState(blob))
    assert (me.x(), me.dx(), me.get(*outs, "time")) == saved
    assert me.errors() == []
    me.free()


@pytest.mark.parametrize("block", NAMES)
def test_many_instantiations_in_one_process(fmus3, block):
    """pythonfmu3's binary imports the entry module once and finds the class by name (no
    borrowed-reference release as in pythonfmu 0.7.0); 100 instances in a row, alternating
    Co-Simulation and Model Exchange.  The binary's sys.path entry per instantiation is
    taken out again by the runtime."""
    before = list(sys.path)
    for k in range(100):
        inst = Inst3(fmus3[block], f"{block}_many_{k}", me=bool(k % 2))
        assert inst.init() is False
        if inst.me:
            assert all(math.isfinite(v) for v in inst.dx())
        else:
            inst.step(0.01)
        inst.free()
    assert sys.path == before


def test_start_time_reaches_the_fmu_through_set_time_or_the_first_step(fmus3):
    """The binary drops fmi3EnterInitializationMode's startTime.  Co-Simulation takes the start
    from the first fmi3DoStep, Model Exchange from fmi3SetTime (also in initialization mode)."""
    res = _quiet(simulate_fmu, str(fmus3["exosystem"]), fmi_type="CoSimulation", start_time=2.0,
                 stop_time=2.5, output_interval=0.01)
    assert res["time"][0] == 2.0 and res["coord_t"][1] == pytest.approx(2.01, abs=1e-12)
    me = Inst3(fmus3["exosystem"], "exo_start", me=True)
    me.fmu.enterInitializationMode(startTime=2.0)
    me.fmu.setTime(2.0)
    me.fmu.exitInitializationMode()
    assert me.get("time", "coord_t") == [2.0, 2.0]
    me.free()


def test_fmi2_and_fmi3_fmus_of_all_blocks_in_one_process_exit_cleanly(fmus, fmus3, tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(EXIT_PROBE)
    r = subprocess.run([sys.executable, str(probe)] + [str(fmus[b]) for b in NAMES]
                       + [str(fmus3[b]) for b in NAMES], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


EXIT_PROBE = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
kept = []
for path in sys.argv[1:]:
    md = read_model_description(path)
    d = extract(path)
    if md.fmiVersion == "2.0":
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName="p",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        f.instantiate(); f.setupExperiment(startTime=0.0)
        f.enterInitializationMode(); f.exitInitializationMode(); f.doStep(0.0, 0.01)
    else:
        for cls, iface in ((FMU3Slave, md.coSimulation), (FMU3Model, md.modelExchange)):
            f = cls(guid=md.guid, unzipDirectory=d, instanceName="p",
                    modelIdentifier=iface.modelIdentifier)
            f.instantiate(); f.enterInitializationMode(); f.exitInitializationMode()
            kept.append(f)
        kept[-2].doStep(0.0, 0.01)
    kept.append(f)
assert "pythonfmu3" not in sys.modules and "pythonfmu" not in sys.modules
print("ok")
"""


# ---------------------------------------------------------------------- the binary patch
def _binary3(fmu):
    with zipfile.ZipFile(fmu) as zf:
        name = next(n for n in zf.namelist() if n.startswith("binaries/x86_64-linux/"))
        return name, zf.read(name)


@pytest.mark.parametrize("block", NAMES)
def test_built_binaries_are_patched(fmus3, block):
    _, data = _binary3(fmus3[block])
    assert is_patched3(data) and not is_patched3(ORIGINAL3)
    diff = [k for k, (a, b) in enumerate(zip(data, ORIGINAL3)) if a != b]
    assert len(data) == len(ORIGINAL3) and len(diff) == 1 and data[diff[0]] == 0xC3  # push -> ret


def test_patch3_is_idempotent_and_refuses_unknown_binaries():
    once = patch_pythonfmu3_binary(ORIGINAL3)
    assert patch_pythonfmu3_binary(once) == once
    with pytest.raises(ElfPatchError, match="not an ELF64"):
        patch_pythonfmu3_binary(b"MZ" + ORIGINAL3[2:])
    s = _symbol_offset(ORIGINAL3, b"finalizePythonInterpreter")
    with pytest.raises(ElfPatchError, match="not pythonfmu3 0.3.4"):
        patch_pythonfmu3_binary(ORIGINAL3[:s] + b"\x90" + ORIGINAL3[s + 1:])


VALGRIND_PROBE = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave
md = read_model_description(sys.argv[1])
d = extract(sys.argv[1])
for k, (cls, iface) in enumerate(((FMU3Slave, md.coSimulation), (FMU3Model, md.modelExchange))):
    f = cls(guid=md.guid, unzipDirectory=d, instanceName=f"probe{k}",
            modelIdentifier=iface.modelIdentifier)
    f.instantiate(); f.enterInitializationMode(); f.exitInitializationMode()
    f.terminate(); f.freeInstance()
"""


@pytest.mark.skipif(VALGRIND_MISSING, reason="valgrind not installed (make system-deps)")
def test_no_use_after_free_at_exit(fmus3, tmp_path):
    """pythonfmu3 0.3.4's binary has pythonfmu 0.7.0's exit-time bug (finalizePythonInterpreter
    after the static destructors); valgrind sees it with the binary as shipped, not with ours."""
    name, _ = _binary3(fmus3["plant"])
    shipped, ours = exit_errors_under_valgrind(fmus3["plant"], name, ORIGINAL3, VALGRIND_PROBE,
                                               tmp_path, timeout=900)
    assert shipped > 0
    assert ours == 0
