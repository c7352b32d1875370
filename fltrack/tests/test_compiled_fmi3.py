"""The compiled FMI 3.0 FMUs (fmus/compiled/fmi3/<block>.fmu, fltrack.build.compiled; the FMI 3
layer fltrack/build/c/fmi3_block.c on block_core.c; docs/compiled.md) of every compiled block
of the registry, against the Python FMI 3.0 FMU of the block (fmus/fmi3/<block>.fmu) and the
core they are both made from: description, binary, Co-Simulation and Model Exchange numbers,
directional and adjoint derivatives, FMU state, the messages and statuses of errors.

The controller's run-time checks (the thrust guards) are in controller/quadrotor/tests/test_compiled.py
beside its FMI 2 ones; the case (iii) loop in system_tests/test_compiled_loop.py."""
import ctypes
import functools
import random
import shutil
import zlib
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from fltrack.build.compiled import COMPILED_BLOCKS, model_identifier3
from fltrack.build.ref_results import experiment, input_table, simulate
from fltrack.fmi3_runtime import expand_states
from fltrack.master.instances import core_for
from fltrack.testing import Fmu3Runner, shared_library_imports, staircase

OK, ERROR = 0, 3
#: the agreement asked for (one step, derivatives, outputs); measured: 0 (bit-identical)
REL_TOL = 1e-12

pytestmark = pytest.mark.parametrize("block", COMPILED_BLOCKS)


def rel_diff(a, b):
    return max((abs(x - y) / max(1.0, abs(y)) for x, y in zip(a, b)), default=0.0)


def _iface(block):
    return core_for(block).interface


@functools.lru_cache(maxsize=None)
def _inputs(block):
    return input_table(block)[1]


def _random_point(block, seed):
    """(core, t, x, u): the core at its start parameters, a state near the initial one and
    inputs near their start values."""
    rng = random.Random(zlib.crc32(f"{block}{seed}".encode()))
    iface = _iface(block)
    core = core_for(block)(iface.start_values())
    x = [v * (1 + rng.uniform(-0.05, 0.05)) + rng.uniform(-0.05, 0.05) for v in core.initial_state()]
    u = [iface.var(n).start + rng.uniform(-0.2, 0.2) for n in iface.inputs]
    return core, rng.uniform(0.0, 5.0), x, u


def _me_at(fmu, name, t, x, u):
    r = Fmu3Runner(fmu, name, me=True)
    assert r.init() == [OK, OK] and not r.terminate_requested
    iface = r.md
    assert r.f["fmi3SetTime"](r.c, t) == OK
    assert r.set_states(x) == OK
    ins = [v.name for v in iface.modelVariables if v.causality == "input"]
    assert r.set(dict(zip(ins, u))) == [OK] * len(u)
    return r


# ---------------------------------------------------------------------- the files
def test_fmpy_validate_passes(compiled3, block):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(compiled3[block])) == []


def test_the_binary_needs_only_libc_and_libm(compiled3, block, tmp_path):
    if shutil.which("nm") is None:
        pytest.fail("nm (binutils) is needed to check the binary's undefined symbols")
    mid = model_identifier3(_iface(block))
    undefined, needed, out = shared_library_imports(
        compiled3[block], f"binaries/x86_64-linux/{mid}.so", tmp_path)
    assert undefined and all("@GLIBC_" in s for s in undefined), out
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert "python" not in out.lower()


def test_every_compliance_gate_passes(compiled3, block):
    """fmpy validate, fmutool -check (FMI 3.0), the structure audit and live probes of every
    declared capability (FMU state, directional derivatives, variable step,
    a second instance) for Co-Simulation and Model Exchange: nothing found."""
    from fltrack.toolchains.compliance import audit
    assert audit(compiled3[block]) == []


def _md(path):
    import zipfile
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def test_the_description_is_the_python_fmi3_fmus(fmus3, compiled3, block):
    """Same variables (every attribute: names, value references, causalities, units, start
    values, descriptions), units, log categories, default experiment and ModelStructure as
    the Python FMI 3 FMU, generated from the same interface table; the interfaces differ in
    the modelIdentifier, the execution tool and the derivatives provided only."""
    py, cc = _md(fmus3[block]), _md(compiled3[block])
    for tag in ("ModelVariables", "UnitDefinitions", "LogCategories", "DefaultExperiment",
                "ModelStructure"):
        a, b = py.find(tag), cc.find(tag)
        assert [(e.tag, e.attrib) for e in a.iter()] == [(e.tag, e.attrib) for e in b.iter()], tag
    assert py.get("modelName") == cc.get("modelName") and cc.get("fmiVersion") == "3.0"
    mid = model_identifier3(_iface(block))
    changed = {"modelIdentifier": mid, "needsExecutionTool": "false",
               "providesDirectionalDerivatives": "true", "providesAdjointDerivatives": "true"}
    for kind in ("ModelExchange", "CoSimulation"):
        a, b = dict(py.find(kind).attrib), dict(cc.find(kind).attrib)
        assert {k: v for k, v in b.items() if a.get(k) != v} == changed, kind
        assert set(a) == set(b)
    names = [s[0] for s in expand_states(_iface(block).states)]
    assert [v.get("name") for v in cc.find("ModelVariables")][len(_iface(block).variables) + 1:] \
        == names + [f"der({n})" for n in names]


def test_the_build_is_reproducible(compiled3, block, tmp_path):
    """A second build gives the same bytes (generated sources, gcc output, zip, token), the
    exosystem's too: its derivatives traced as a function of their own (TRACED_CALLS) come
    out the same in every trace, and its gcc run takes seconds since they are called, not
    inlined (docs/compiled.md)."""
    from fltrack.build import compiled
    from fltrack.build.compiled import build_compiled3
    compiled.clear_caches()  # trace and compile again, not the process's cached sources
    assert build_compiled3(block, tmp_path).read_bytes() == compiled3[block].read_bytes()


def test_the_build_says_what_is_missing(block, monkeypatch, tmp_path):
    import sys

    from fltrack.build.c_plant import CBuildError
    from fltrack.build.compiled import build_compiled3
    with pytest.raises(CBuildError, match="C compiler 'no-such-cc' not found"):
        build_compiled3(block, tmp_path, cc="no-such-cc")
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(CBuildError, match="generated with CasADi, which is not installed"):
        build_compiled3(block, tmp_path)
    assert not list(tmp_path.iterdir())


def test_no_events(compiled3, block):
    """A model without events as FMI 3.0 asks: no event indicators, event mode and
    fmi3UpdateDiscreteStates change nothing and ask for nothing, fmi3CompletedIntegratorStep
    asks for no event; a Co-Simulation instance with eventModeUsed (hasEventMode is false)
    is refused with a message."""
    from fmpy.fmi3 import (fmi3Boolean, fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback,
                           fmi3LogMessageCallback)
    core, t, x, u = _random_point(block, "events")
    r = _me_at(compiled3[block], "events", t, x, u)
    n = ctypes.c_size_t(99)
    assert r.f["fmi3GetNumberOfEventIndicators"](r.c, ctypes.byref(n)) == OK and n.value == 0
    assert r.f["fmi3GetNumberOfContinuousStates"](r.c, ctypes.byref(n)) == OK and n.value == len(x)
    before = r.states("fmi3GetContinuousStateDerivatives")
    assert r.f["fmi3EnterEventMode"](r.c) == OK
    flags = [fmi3Boolean(True) for _ in range(5)]
    nxt = ctypes.c_double(-1.0)
    assert r.f["fmi3UpdateDiscreteStates"](r.c, *[ctypes.byref(b) for b in flags],
                                           ctypes.byref(nxt)) == OK
    assert [b.value for b in flags] == [False] * 5
    assert r.f["fmi3EnterContinuousTimeMode"](r.c) == OK
    enter, term = fmi3Boolean(True), fmi3Boolean(True)
    assert r.f["fmi3CompletedIntegratorStep"](r.c, True, ctypes.byref(enter),
                                              ctypes.byref(term)) == OK
    assert (enter.value, term.value) == (False, False)
    assert r.states() == (OK, x) and r.states("fmi3GetContinuousStateDerivatives") == before
    assert r.errors() == []
    log = []
    cb = fmi3LogMessageCallback(lambda env, st, cat, msg: log.append(msg.decode()))
    c = r.f["fmi3InstantiateCoSimulation"](b"ev", r.md.guid.encode(), b"", False, True, True,
                                           False, None, 0, fmi3InstanceEnvironment(), cb,
                                           fmi3IntermediateUpdateCallback())
    r.free()
    assert not c and "eventModeUsed is not supported" in log[0]


# ---------------------------------------------------------------------- numbers
def test_cosimulation_of_the_reference_experiment_is_the_python_fmi3_fmus(fmus3, compiled3, block):
    """fmpy's CS driver, the block's reference experiment (fltrack/build/ref_results.py):
    every output at every step equal to the Python FMI 3 FMU's (bound 1e-12 relative;
    measured 0)."""
    names, want = simulate(block, fmus3[block], _inputs(block))
    names2, got = simulate(block, compiled3[block], _inputs(block))
    assert names == names2 and len(got) == len(want) > 10
    worst = max(rel_diff(got[n], want[n]) for n in ["time"] + names)
    print(f"{block} CS, {len(got)} rows: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_model_exchange_through_fmpy_is_the_python_fmi3_fmus(fmus3, compiled3, block):
    """fmpy's ME driver (CVode at rtol 1e-6; the inputs a zero-order hold, docs/fmi3.md) on
    the reference experiment: the same right-hand sides give the same solution (bound 1e-12
    relative; measured 0)."""
    from contextlib import redirect_stdout
    from io import StringIO

    from fmpy import simulate_fmu
    ex = experiment(block)
    runs = []
    for fmu in (fmus3[block], compiled3[block]):
        with redirect_stdout(StringIO()):
            runs.append(simulate_fmu(str(fmu), fmi_type="ModelExchange", start_time=ex["start"],
                                     stop_time=ex["stop"], output_interval=ex["step"],
                                     relative_tolerance=1e-6, start_values=dict(ex["parameters"]),
                                     input=staircase(_inputs(block)), record_events=False))
    want, got = runs
    assert len(got) == len(want) > 10 and got.dtype.names == want.dtype.names
    worst = max(rel_diff(got[n], want[n]) for n in want.dtype.names)
    print(f"{block} ME (CVode rtol 1e-6), {len(got)} rows: max relative difference {worst:.3g}")
    assert worst <= REL_TOL
    assert all(np.all(np.isfinite(got[n])) for n in got.dtype.names)


@pytest.mark.parametrize("h", [0.01, 0.05, 0.0137])
def test_steps_are_the_cores(compiled3, block, h):
    """fmi3DoStep with new inputs (near their start values) before each of 5 steps, and the
    outputs read after each set (direct feedthrough) and after each step, against the
    core's step and outputs from the same state and inputs (bound 1e-12 relative; measured
    0).  A step the core refuses (ModelError) is fmi3Error with the core's message."""
    from fltrack.contract import ModelError
    iface = _iface(block)
    core = core_for(block)(iface.start_values())
    x, t = core.initial_state(), 0.0
    r = Fmu3Runner(compiled3[block], "steps")
    assert r.init() == [OK, OK]
    worst = 0.0
    for k in range(5):
        u = _random_point(block, f"step{h}{k}")[3]
        assert r.set(dict(zip(iface.inputs, u))) == [OK] * len(u)
        worst = max(worst, rel_diff(r.get(*iface.outputs), core.outputs(t, x, u)))
        try:
            x = core.step(t, h, x, u)
        except ModelError as exc:
            assert r.step(h) == (ERROR, True)
            assert r.errors()[-1] == f"{iface.model_name}: {exc}"
            break
        assert r.step(h) == (OK, False)
        t += h
        worst = max(worst, rel_diff(r.get(*iface.outputs), core.outputs(t, x, u)))
    r.free()
    print(f"{block}, h = {h}: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_model_exchange_derivatives_and_outputs_are_the_cores(compiled3, block):
    """fmi3GetContinuousStateDerivatives, the der(x.*) variables and the outputs at 10 random
    points (time, states, inputs) against the core (bound 1e-12 relative; measured 0)."""
    iface = _iface(block)
    worst = 0.0
    for k in range(10):
        core, t, x, u = _random_point(block, k)
        r = _me_at(compiled3[block], f"me{k}", t, x, u)
        st, dx = r.states("fmi3GetContinuousStateDerivatives")
        assert st == OK, r.errors()
        names = [s[0] for s in expand_states(iface.states)]
        assert r.get(*[f"der({n})" for n in names]) == dx
        assert r.get("time") == [t] and r.states()[1] == x
        y = r.get(*iface.outputs)
        worst = max(worst, rel_diff(dx, core.derivatives(t, x, u)),
                    rel_diff(y, core.outputs(t, x, u)))
        r.free()
    print(f"{block} ME: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_directional_and_adjoint_derivatives(compiled3, block):
    """fmi3GetDirectionalDerivative of all derivatives and outputs with respect to all states
    and inputs against central differences of the core (step 1e-6; bound 1e-6 relative to
    max(1, |entry|)); fmi3GetAdjointDerivative gives the same matrix, entry for entry, and
    a random seed the matrix times it."""
    iface = _iface(block)
    core, t, x, u = _random_point(block, "jac")
    r = _me_at(compiled3[block], "jac", t, x, u)
    fmu = r.fmu
    n = len(x)
    states = [s[0] for s in expand_states(iface.states)]
    unknowns = [r.vr[f"der({s})"] for s in states] + [r.vr[o] for o in iface.outputs]
    knowns = [r.vr[s] for s in states] + [r.vr[i] for i in iface.inputs]

    def f(z):
        return core.derivatives(t, z[:n], z[n:]) + core.outputs(t, z[:n], z[n:])

    z0, eps = x + u, 1e-6
    J = np.zeros((len(unknowns), len(knowns)))
    worst = 0.0
    for j in range(len(knowns)):
        seed = [0.0] * len(knowns)
        seed[j] = 1.0
        J[:, j] = fmu.getDirectionalDerivative(unknowns, knowns, seed)
        zp, zm = list(z0), list(z0)
        zp[j] += eps
        zm[j] -= eps
        fd = [(a - b) / (2 * eps) for a, b in zip(f(zp), f(zm))]
        worst = max(worst, max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(J[:, j], fd)))
    print(f"{block}: directional derivatives vs central differences: max relative "
          f"difference {worst:.3g} ({J.shape[0]} x {J.shape[1]})")
    assert worst <= 1e-6
    rows = np.array([fmu.getAdjointDerivative(unknowns, knowns,
                                              [1.0 * (i == k) for i in range(len(unknowns))],
                                              nSensitivity=len(knowns))
                     for k in range(len(unknowns))])  # row k: seed e_k, w^T J
    assert np.array_equal(rows, J)
    rng = np.random.default_rng(5)
    v = rng.uniform(-1, 1, len(knowns))
    assert np.allclose(fmu.getDirectionalDerivative(unknowns, knowns, list(v)), J @ v,
                       rtol=1e-12, atol=1e-12 * float(np.abs(J).max()))
    # a value reference that is neither: refused with a message
    st = r.f["fmi3GetDirectionalDerivative"](r.c, *r._vrs([r.vr["time"]]), *r._vrs(knowns[:1]),
                                             (ctypes.c_double * 1)(1.0), 1,
                                             (ctypes.c_double * 1)(), 1)
    assert st == ERROR and "is not a state derivative or an output" in r.errors()[-1]
    r.free()


def test_fmu_state_serialize_round_trip(compiled3, block):
    """CS: replay from a saved and from a serialized-and-restored FMU state is bit-identical;
    a serialized state one byte short is refused.  ME: time, states, derivatives and outputs
    come back exactly."""
    from fmpy.fmi3 import fmi3FMUState
    iface = _iface(block)
    r = Fmu3Runner(compiled3[block], "state")
    assert r.init() == [OK, OK]
    for _ in range(10):
        assert r.step(0.01) == (OK, False)
    state = fmi3FMUState()
    assert r.f["fmi3GetFMUState"](r.c, ctypes.byref(state)) == OK
    blob = r.fmu.serializeFMUState(state)
    t0 = r.t

    def replay():
        out = []
        for _ in range(10):
            assert r.step(0.01) == (OK, False)
            out.append(r.get(*iface.outputs))
        return out

    first = replay()
    assert r.f["fmi3SetFMUState"](r.c, state) == OK
    r.t = t0
    assert replay() == first
    restored = r.fmu.deserializeFMUState(blob)
    assert r.fmu.serializeFMUState(restored) == blob
    assert r.f["fmi3SetFMUState"](r.c, restored) == OK
    r.t = t0
    assert replay() == first
    buf = (ctypes.c_uint8 * len(blob)).from_buffer_copy(blob)
    other = fmi3FMUState()
    assert r.f["fmi3DeserializeFMUState"](r.c, buf, len(blob) - 1, ctypes.byref(other)) == ERROR
    assert "not a state of this FMU" in r.errors()[-1]
    r.f["fmi3FreeFMUState"](r.c, ctypes.byref(state))
    r.f["fmi3FreeFMUState"](r.c, ctypes.byref(restored))
    r.free()
    core, t, x, u = _random_point(block, "state")
    me = _me_at(compiled3[block], "me_state", t, x, u)
    saved = (me.states(), me.states("fmi3GetContinuousStateDerivatives"),
             me.get("time", *iface.outputs))
    st = fmi3FMUState()
    assert me.f["fmi3GetFMUState"](me.c, ctypes.byref(st)) == OK
    blob = me.fmu.serializeFMUState(st)
    me.f["fmi3SetTime"](me.c, t + 1.0)
    me.set_states([v + 0.1 for v in x])
    me.fmu.setFMUState(me.fmu.deserializeFMUState(blob))
    assert (me.states(), me.states("fmi3GetContinuousStateDerivatives"),
            me.get("time", *iface.outputs)) == saved
    assert me.errors() == []
    me.free()


def test_integer_parameters(fmus3, compiled3, block):
    """fmi3GetInt32/SetInt32 on the table's Integer parameters as the Python FMI 3 FMU: the
    start values read back, a set before initialization sticks, a set after it is refused
    with the same message."""
    ints = [v.name for v in _iface(block).variables if v.type == "Integer"]
    if not ints:
        pytest.skip(f"{block} has no Integer variable")
    from fmpy.fmi3 import fmi3Int32
    logs = {}
    for kind, fmu in (("python", fmus3[block]), ("compiled", compiled3[block])):
        r = Fmu3Runner(fmu, f"int_{kind}")
        st, values = r.get_status("fmi3GetInt32", fmi3Int32, ints)
        assert st == OK and values == [int(_iface(block).var(n).start) for n in ints]
        assert r.set({ints[0]: values[0]}) == [OK]
        assert r.init()[-1] == OK, r.errors()
        assert r.get_status("fmi3GetInt32", fmi3Int32, ints[:1]) == (OK, values[:1])
        st = r.set({ints[0]: values[0] + 1})
        assert st == ([ERROR] if kind == "compiled" else [OK])
        logs[kind] = r.errors()
        r.free()
    assert logs["compiled"] == logs["python"] and "is fixed" in logs["python"][0]


# ---------------------------------------------------------------------- errors
def _bad(block):
    """(name, {name: -1.0}): a parameter the block's core requires > 0 -- its substep
    max_substep, or for a block without one (the rigid-body controller, whose step is exact)
    its pole."""
    name = "max_substep" if "max_substep" in _iface(block).parameters else "pole"
    return name, {name: -1.0}


def test_a_bad_parameter_gives_the_python_fmi3_fmus_messages(fmus3, compiled3, block):
    """CS: the core's message at initialization, then fmi3DoStep fmi3Error with
    terminateSimulation and 'cannot step: <the message>' -- the Python FMI 3 FMU's messages
    and doStep statuses (its fmi3ExitInitializationMode cannot return fmi3Error: the compiled
    one does).  ME: fmi3UpdateDiscreteStates asks for termination with the same message."""
    seen = {}
    name, bad = _bad(block)
    for kind, fmu in (("python", fmus3[block]), ("compiled", compiled3[block])):
        r = Fmu3Runner(fmu, f"bad_{kind}")
        st = r.init(bad)
        assert st == [OK, OK, ERROR if kind == "compiled" else OK]
        assert r.step(0.01) == (ERROR, True)
        seen[kind] = r.errors()
        r.free()
        me = Fmu3Runner(fmu, f"bad_me_{kind}", me=True)
        me.init(bad)
        assert me.terminate_requested
        seen[kind, "me"] = me.errors()
        st, dx = me.states("fmi3GetContinuousStateDerivatives")
        if kind == "compiled":
            assert st == ERROR
        else:  # its binary cannot return an error status
            assert st == OK and all(v != v for v in dx)
        seen[kind, "der"] = me.errors()[-1]
        me.free()
    assert seen["compiled"] == seen["python"]
    assert seen["compiled", "me"] == seen["python", "me"]
    msg = seen["python"][0]
    assert msg.startswith(f"{_iface(block).model_name}: parameter '{name}': ")
    assert seen["python"][1] == f"{_iface(block).model_name}: cannot step: {msg}"
    assert seen["python", "me"][1].endswith(f"requesting termination: {msg.split(': ', 1)[1]}")
    why = msg.split(": ", 1)[1]
    assert seen["compiled", "der"] == f"{_iface(block).model_name}: cannot evaluate the derivatives: {why}"
    assert seen["python", "der"] == (f"{_iface(block).model_name}: cannot evaluate the derivatives "
                                     f"(NaN returned): {why}")


def test_a_non_finite_state_gives_the_python_fmi3_fmus_message(fmus3, compiled3, block):
    """ME: fmi3SetContinuousStates with non-finite entries is refused with the Python FMI 3
    FMU's message naming the states (compiled: fmi3Error and the state kept)."""
    logs = {}
    for kind, fmu in (("python", fmus3[block]), ("compiled", compiled3[block])):
        r = Fmu3Runner(fmu, f"nan_state_{kind}", me=True)
        r.init()
        x0 = r.states()[1]
        bad = [float("nan")] + x0[1:-1] + [float("-inf")]
        assert r.set_states(bad) == (ERROR if kind == "compiled" else OK)
        if kind == "compiled":
            assert r.states() == (OK, x0)
        logs[kind] = r.errors()
        r.free()
    assert logs["compiled"] == logs["python"] and len(logs["python"]) == 1
    assert "fmi3SetContinuousStates: state x." in logs["python"][0]


def test_misused_variables_give_the_python_fmi3_fmus_messages(fmus3, compiled3, block):
    """A get or set of the wrong type, of time, a state, a derivative, an output, a fixed
    parameter, an unknown value reference, a non-finite input: the Python FMI 3 FMU's
    messages (it returns fmi3OK, bound by its binary; the compiled FMU fmi3Error)."""
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Int32, fmi3Int64
    iface = _iface(block)
    n_table = len(iface.variables)
    n = iface.n_states
    p0 = next(v.name for v in iface.variables
              if v.causality == "parameter" and v.type == "Real")
    other = [i for i, v in enumerate(iface.variables) if v.type != "Real"]
    logs, statuses = {}, {}
    for kind, fmu in (("python", fmus3[block]), ("compiled", compiled3[block])):
        r = Fmu3Runner(fmu, f"misuse_{kind}")
        assert r.init() == [OK, OK]
        sts = [r.get_status("fmi3GetInt32", fmi3Int32, [p0])[0],
               r.get_status("fmi3GetBoolean", fmi3Boolean, [p0])[0],
               r.get_status("fmi3GetInt64", fmi3Int64, [p0])[0],
               r.get_status("fmi3GetFloat64", fmi3Float64, [n_table + 1 + 2 * n + 7])[0]]
        if other:
            sts.append(r.get_status("fmi3GetFloat64", fmi3Float64, other[:1])[0])
        for vr in (n_table, n_table + 1, n_table + 1 + n, r.vr[iface.outputs[0]], r.vr[p0]):
            sts.append(r.f["fmi3SetFloat64"](r.c, *r._vrs([vr]), (fmi3Float64 * 1)(1.0), 1))
        sts.append(r.set({iface.inputs[0]: float("nan")})[0])  # refused (compiled: not stored)
        logs[kind], statuses[kind] = r.errors(), sts
        r.free()
    assert logs["compiled"] == logs["python"]
    assert len(logs["python"]) == len(statuses["python"])
    assert set(statuses["python"]) == {OK} and set(statuses["compiled"]) == {ERROR}
    print("\n".join(logs["compiled"]))
