"""FMU-level tests common to every block: validation, standalone runs, independence of
instances, reproducible builds, unique bundled modules, FMU state."""
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fltrack.blocks import NAMES
from fltrack.build.bundle import bundle_sources
from fltrack.build.fmi2 import fmu_files
from fltrack.master.instances import core_for
from fltrack.testing import FmuRunner


@pytest.mark.parametrize("block", NAMES)
def test_fmpy_validate_passes(fmus, block):
    assert validate_fmu(str(fmus[block])) == []


@pytest.mark.parametrize("block", NAMES)
def test_model_structure_lists_outputs_and_initial_unknowns(fmus, block):
    md = read_model_description(str(fmus[block]))
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    iface = core_for(block).interface
    for u in md.outputs:
        assert {d.name for d in u.dependencies} == set(iface.var(u.variable.name).feedthrough)
    for v in md.modelVariables:
        assert v.description
        if v.type == "Real":
            assert v.unit


@pytest.mark.parametrize("block", NAMES)
def test_runs_alone_under_simulate_fmu(fmus, block):
    res = simulate_fmu(str(fmus[block]), stop_time=2.0, output_interval=0.01)
    assert len(res) == 201
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), name


def test_plant_alone_matches_its_core(fmus):
    start = {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "thrust": 3.0, "torque_body[1]": 0.2,
             "dist_angaccel_body[3]": 0.5, "M": 2.0}
    res = simulate_fmu(str(fmus["plant"]), stop_time=1.0, output_interval=0.01, start_values=start)
    core_cls = core_for("plant")
    iface = core_cls.interface
    p = {n: iface.var(n).start for n in iface.parameters}
    p.update({k: v for k, v in start.items() if k in p})
    core = core_cls(p)
    u = [iface.var(n).start for n in iface.inputs]
    for k, v in start.items():
        if k in iface.inputs:
            u[iface.inputs.index(k)] = v
    x = core.initial_state()
    for k in range(100):
        x = core.step(0.01 * k, 0.01, x, u)
    y = dict(zip(iface.outputs, core.outputs(1.0, x, u)))
    for name in ("o_world[3]", "R[1,2]", "Omega_body[1]"):
        # same code; fmpy's step sizes differ from 0.01 in the last bit, hence not bitwise
        assert res[name][-1] == pytest.approx(y[name], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("block", NAMES)
def test_many_instantiations_in_one_process(fmus, block):
    """pythonfmu's binary over-releases the entry module's namespace on every
    fmi2Instantiate; the generated entry module compensates (see fltrack.build.fmi2)."""
    for k in range(100):
        r = FmuRunner(fmus[block], f"{block}_many_{k}")
        assert r.init() == [0, 0, 0]
        assert r.step(0.01) == 0
        r.free()


#: per block: a parameter with two values, and an output that depends on it
PARAM = {"plant": ("M", 1.0, 3.0), "exosystem": ("kp", 0.5, 2.0), "controller": ("pole", 5.0, 3.0),
         "pvtol_plant": ("M", 1.0, 3.0), "pvtol_controller": ("pole", 5.0, 3.0),
         "rigidbody_plant": ("M", 1.0, 3.0), "rigidbody_controller": ("M0", 1.0, 3.0)}
OUT = {"plant": "o_world[3]", "exosystem": "target_pos[1]", "controller": "thrust",
       "pvtol_plant": "o_world[2]", "pvtol_controller": "thrust",
       "rigidbody_plant": "o_world[3]", "rigidbody_controller": "force_body[3]"}


@pytest.mark.parametrize("block", NAMES)
def test_two_instances_in_one_process_are_independent(fmus, block):
    name, a, b = PARAM[block]
    out = OUT[block]

    def run(values_by_instance, interleave):
        runners = {k: FmuRunner(fmus[block], f"{block}_{k}") for k in values_by_instance}
        for k, r in runners.items():
            assert r.init(**{name: values_by_instance[k]}) == [0] * 4
        res = {k: [] for k in runners}
        order = list(runners) if interleave else None
        for _ in range(50):
            for k in (order or runners):
                assert runners[k].step(0.02) == 0
                res[k].append(runners[k].get(out)[0])
        for r in runners.values():
            r.free()
        return res

    together = run({"A": a, "B": b}, interleave=True)
    alone_a = run({"A": a}, interleave=False)["A"]
    alone_b = run({"B": b}, interleave=False)["B"]
    assert together["A"] == alone_a and together["B"] == alone_b
    assert together["A"] != together["B"]


@pytest.mark.parametrize("block", NAMES)
def test_build_is_reproducible(block, tmp_path):
    one = fmu_files(block)
    two = fmu_files(block)
    assert one == two
    md = one["modelDescription.xml"].decode()
    assert "generationDateAndTime" not in md
    from fltrack.build.fmi2 import build_fmu
    p1 = build_fmu(block, tmp_path / "a")
    p2 = build_fmu(block, tmp_path / "b")
    assert p1.read_bytes() == p2.read_bytes()


def test_guid_changes_with_the_sources(monkeypatch):
    import fltrack.build.fmi2 as build
    before = build.fmu_files("plant")["modelDescription.xml"]
    real = build.bundle_sources

    def patched(block):
        src = real(block)
        src["plant/core.py"] = src["plant/core.py"] + b"\n# changed\n"
        return src

    monkeypatch.setattr(build, "bundle_sources", patched)
    after = build.fmu_files("plant")["modelDescription.xml"]
    guid = lambda md: md.split(b'guid="')[1].split(b'"')[0]
    assert guid(before) != guid(after)


def test_bundled_modules_have_names_unique_to_their_fmu(fmus):
    tops = {}
    for block, path in fmus.items():
        with zipfile.ZipFile(path) as zf:
            names = {n.split("/")[1].removesuffix(".py") for n in zf.namelist()
                     if n.startswith("resources/") and n.count("/") >= 1 and not n.endswith(".txt")}
        assert all(n.startswith(f"fltrack_{block}_") for n in names), names
        tops[block] = names
    assert not set.intersection(*tops.values())


@pytest.mark.parametrize("block", NAMES)
def test_bundle_needs_only_the_standard_library(block):
    import ast
    for name, src in bundle_sources(block).items():
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in sys.stdlib_module_names for a in node.names), name
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                assert node.module.split(".")[0] in sys.stdlib_module_names, name


@pytest.mark.parametrize("block", NAMES)
def test_fmu_state_replay_is_bit_identical(fmus, block):
    start = {"plant": {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "thrust": 2.0, "torque_body[1]": 0.3},
             "exosystem": {"oV0_world[1]": -50.0},
             "controller": {"Omega_body[1]": 0.5, "target_pos[1]": 1.0},
             "pvtol_plant": {"theta0": 3.0, "thrust": 2.0, "torque": 0.3},
             "pvtol_controller": {"omega": 0.5, "target_pos[1]": 1.0},
             "rigidbody_plant": {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "force_body[1]": 0.5,
                                 "torque_body[1]": 0.3},
             "rigidbody_controller": {"Omega_body[1]": 0.5, "target_pos[1]": 1.0}}[block]

    r = FmuRunner(fmus[block], f"{block}_state")
    assert r.init(**start) == [0] * (3 + len(start))
    outs = [v.name for v in r.md.modelVariables if v.causality == "output"]
    for _ in range(10):
        assert r.step(0.01) == 0
    r.fmu.component = r.c
    state = r.fmu.getFMUstate()
    t_saved = r.t

    def replay(from_state=None):
        if from_state is not None:
            r.fmu.setFMUstate(from_state)
            r.t = t_saved
        values = []
        for _ in range(20):
            assert r.step(0.01) == 0
            values.append(r.get(*outs))
        return values

    first = replay()
    assert replay(state) == first
    # serialized and restored
    assert replay(r.fmu.deSerializeFMUstate(r.fmu.serializeFMUstate(state))) == first
    r.fmu.freeFMUstate(state)
    r.free()
