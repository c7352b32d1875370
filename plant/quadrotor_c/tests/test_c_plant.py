"""The independent C plant (plant/quadrotor_c/, built into fmus/c_plant.fmu by fltrack.build.c_plant): the
interface contract, FMI compliance, the model against the Python plant, and its errors.

The C plant shares no code with plant/quadrotor/: the contract (names, units, causality, start
values) is what the two have in common, and it is checked here against plant/quadrotor/interface.py
and the Python plant's own modelDescription.xml.

Agreement with the Python plant, and where the tolerances come from.  Both plants integrate
a communication step with 4th-order one-step methods (Python: RKMK4 on SO(3); C: RK4 on all
18 states plus a projection of R onto SO(3)), both with max_substep = 10 ms.  Their global
errors e_C, e_Py are O(dt^4), and both converge to the same exact solution (inputs held over
each communication step), so |C - Py| <= e_C + e_Py.  Each error is estimated by Richardson
extrapolation from a second run at max_substep = 5 ms: e ~ 16/15 |x(10 ms) - x(5 ms)|
(measured error ratio per halving: 16.0-16.4 for the C plant, so the estimate is sound).
The tests compute these estimates and require |C - Py| <= 2 (e_C + e_Py) per variable.
Measured on the reference experiment of the plant (fltrack.build.ref_results, 10 s, upside-down
start, thrust 3 + sin t): |C - Py| = 6.1e-10 m in o_world (estimate bound 3.0e-9 m),
1.4e-10 in R (1.5e-10), 5.0e-10 m/s in v_world, 1e-16 rad/s in Omega_body.

Model exchange (CVode through fmpy) is compared with the Python plant on the same
experiment with the inputs given as a staircase (held over each 10 ms, as in
co-simulation): fmpy sets inputs only at communication points while CVode integrates past
them, so a smooth input table would not be the same problem.  CVode's error is estimated
as |x(rtol 1e-11) - x(rtol 1e-12)| (the error at 1e-11; the one at 1e-12 is smaller):
measured |ME - Py| = 2.5e-8 m in o_world against 5.3e-7 m.
"""
import contextlib
import io
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE
from fltrack.build.ref_results import EXPERIMENTS, input_table
from c_plant_testlib import (GENERIC, GROUPS, NX, OK, Inst, outputs_of, parameters,
                             value_of)


def test_contract_names_units_causality_start(c_plant_fmu, fmus):
    """Every variable of plant/quadrotor/interface.py, with the same causality, variability, initial,
    type, unit and start as in the Python plant's modelDescription; nothing else is an
    input, output or parameter; the value references are the C plant's own."""
    md = read_model_description(str(c_plant_fmu))
    cv = {v.name: v for v in md.modelVariables}
    pv = {v.name: v for v in read_model_description(str(fmus["plant"])).modelVariables}
    for v in INTERFACE.variables:
        assert v.name in cv, f"the C plant has no variable {v.name!r}"
        c, p = cv[v.name], pv[v.name]
        assert (c.causality, c.variability, c.initial, c.type) == \
            (p.causality, p.variability, p.initial, p.type) == \
            (v.causality, p.variability, p.initial, v.type), v.name
        assert c.unit == p.unit == (v.unit or None), v.name  # a Boolean has no unit
        start = value_of(c.start, c.type)
        assert start == v.start == value_of(p.start, p.type), v.name
        if v.frame:
            assert f"{v.frame} frame" in c.description, (v.name, c.description)
    public = {n for n, v in cv.items() if v.causality in ("input", "output", "parameter")}
    assert public == set(INTERFACE.index)
    # the rest: 18 continuous states and their derivatives, all local
    local = [v for v in md.modelVariables if v.causality == "local"]
    assert len(local) == 2 * NX and len(md.modelVariables) == len(INTERFACE.variables) + 2 * NX
    assert md.numberOfContinuousStates == NX and md.numberOfEventIndicators == 0
    assert [d.variable.name for d in md.derivatives][:1] == ["der(state.R[1,1])"]
    assert all(d.variable.derivative.causality == "local" for d in md.derivatives)
    # own value references: none equal to the Python plant's, all from 1000 on
    assert all(cv[n].valueReference != pv[n].valueReference for n in INTERFACE.index)
    assert min(v.valueReference for v in md.modelVariables) == 1000
    assert len({v.valueReference for v in md.modelVariables}) == len(md.modelVariables)
    # and they are not in the contract's order either
    order = sorted(INTERFACE.index, key=lambda n: cv[n].valueReference)
    assert order != [v.name for v in INTERFACE.variables]
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "c_plant"


def test_fmu_contents_and_deterministic_build(c_plant_fmu, tmp_path):
    from fltrack.build.c_plant import build_c_plant
    with zipfile.ZipFile(c_plant_fmu) as zf:
        names = zf.namelist()
        assert names == sorted(names)
        assert {"modelDescription.xml", "binaries/linux64/c_plant.so", "sources/c_plant.c",
                "sources/build.txt", "documentation/index.html"} <= set(names)
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in zf.infolist())
        binary = zf.read("binaries/linux64/c_plant.so")
    assert b"libpython" not in binary and b"Py_Initialize" not in binary
    again = build_c_plant(tmp_path, force=True)
    assert again.read_bytes() == c_plant_fmu.read_bytes()


def test_no_mutable_global_data(c_plant_fmu, tmp_path):
    """Several instances per process are independent: the binary has no writable data of
    its own (only the C runtime's; the name tables are const, in .data.rel.ro)."""
    import shutil
    import subprocess
    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    so = tmp_path / "c_plant.so"
    with zipfile.ZipFile(c_plant_fmu) as zf:
        so.write_bytes(zf.read("binaries/linux64/c_plant.so"))
    syms = subprocess.run(["nm", str(so)], capture_output=True, text=True, check=True).stdout
    writable = {line.split()[-1] for line in syms.splitlines()
                if len(line.split()) == 3 and line.split()[1] in "bBdD"}
    crt = {"completed.0", "__dso_handle", "__TMC_END__", "_DYNAMIC", "_GLOBAL_OFFSET_TABLE_",
           "__do_global_dtors_aux_fini_array_entry", "__frame_dummy_init_array_entry"}
    names = {"IN_NAMES", "OUT_NAMES", "PAR_NAMES", "STATE_NAMES"}  # const char *const[]
    assert writable - crt - names == set(), writable - crt - names
    sections = subprocess.run(["objdump", "-t", str(so)], capture_output=True, text=True).stdout
    for n in names:
        assert any(n in line and ".data.rel.ro" in line for line in sections.splitlines()), n


def test_build_errors_name_what_is_missing(tmp_path, monkeypatch):
    import fmpy
    from fltrack.build.c_plant import CBuildError, build_c_plant
    with pytest.raises(CBuildError, match="C compiler 'no-such-gcc' not found on PATH"):
        build_c_plant(tmp_path, cc="no-such-gcc")
    monkeypatch.setattr(fmpy, "__file__", str(tmp_path / "fmpy" / "__init__.py"))
    with pytest.raises(CBuildError, match=r"FMI 2 header fmi2Functions.h not found in .*c-code"):
        build_c_plant(tmp_path)


def test_fmpy_validate_and_the_compliance_audit(c_plant_fmu):
    """fmpy's validation, fmutool -check and the capability audit (which probes FMU state
    get/set/serialize, variable step sizes and a second instance, as declared)."""
    from fmpy.validation import validate_fmu
    from fltrack.toolchains.compliance import audit
    assert validate_fmu(str(c_plant_fmu)) == []
    assert audit(c_plant_fmu) == []


# ------------------------------------------------------------------ model structure
def _declared(section):
    return {u.variable.name: {d.name for d in (u.dependencies or [])} for u in section}


def test_outputs_and_derivatives_dependencies_are_exact(c_plant_fmu):
    """Perturb each state and each input at a generic point (non-diagonal I, R not even a
    rotation): the derivatives and outputs that change are exactly the declared
    dependencies of ModelStructure/Derivatives and /Outputs (orthonormality_error, a max,
    moves with fewer).  No output depends on an input (no direct feedthrough)."""
    r = Inst(c_plant_fmu, "me", "structure")
    assert r.init(GENERIC) == [OK] * (len(GENERIC) + 5)
    md = r.md
    states = [d.variable.derivative.name for d in md.derivatives]
    ders = [d.variable.name for d in md.derivatives]
    outs = outputs_of(md)
    rng = np.random.default_rng(7)
    x0 = rng.uniform(-1.0, 1.0, NX)
    u0 = {n: float(rng.uniform(-1.0, 1.0)) for n in INTERFACE.inputs}
    assert r.set_x(x0) == OK and r.set(u0) == [OK] * len(u0)
    d0, y0 = r.dx(), np.array(r.get(outs))
    found_d = {n: set() for n in ders}
    found_y = {n: set() for n in outs}

    def record(name):
        d, y = r.dx(), np.array(r.get(outs))
        for k in np.flatnonzero(d != d0):
            found_d[ders[k]].add(name)
        for k in np.flatnonzero(y != y0):
            found_y[outs[k]].add(name)

    for k, s in enumerate(states):
        x = x0.copy()
        x[k] += 0.37
        r.set_x(x)
        record(s)
    r.set_x(x0)
    for n, v in u0.items():
        r.set({n: v + 0.37})
        record(n)
        r.set({n: v})
    assert found_d == _declared(md.derivatives)
    # orthonormality_error is a max over entries of R^T R - I: a perturbation moves it
    # only through the entry that attains the max, so only "found <= declared" holds
    declared_y = _declared(md.outputs)
    assert found_y.pop("orthonormality_error") <= declared_y["orthonormality_error"] == set(
        states[:9])
    assert found_y == {n: d for n, d in declared_y.items() if n != "orthonormality_error"}
    # only the applied commands depend on an input (each on its own command)
    applied = {"thrust_applied": {"thrust"},
               **{f"torque_applied_body[{i}]": {f"torque_body[{i}]"} for i in (1, 2, 3)}}
    assert {n: deps & set(INTERFACE.inputs) for n, deps in found_y.items()
            if deps & set(INTERFACE.inputs)} == applied
    r.free()


def test_initial_unknowns_dependencies(c_plant_fmu):
    """In initialization mode every initial unknown (outputs, states, derivatives) changes
    only with the parameters and inputs declared in ModelStructure/InitialUnknowns; those
    declared are all found, except that an entry of R is declared to depend on all nine
    entries of R0 (R0 is projected onto SO(3)) and a perturbation may move fewer."""
    r = Inst(c_plant_fmu, "me", "initial")
    f = r.f
    assert f["fmi2SetupExperiment"](r.c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert r.set(GENERIC) == [OK] * len(GENERIC)
    assert f["fmi2EnterInitializationMode"](r.c) == OK
    unknowns = [u.variable.name for u in r.md.initialUnknowns]
    declared = _declared(r.md.initialUnknowns)
    u0 = {n: 0.1 * (k + 1) for k, n in enumerate(INTERFACE.inputs)}
    r.set(u0)
    base = np.array(r.get(unknowns))
    found = {n: set() for n in unknowns}
    knowns = {**GENERIC, **u0}
    for n, v in knowns.items():
        r.set({n: v + (1e-8 if n.startswith("R0") else 0.37)})
        for k in np.flatnonzero(np.array(r.get(unknowns)) != base):
            found[unknowns[k]].add(n)
        r.set({n: v})
    for n in unknowns:
        assert found[n] <= declared[n], n
        # the limits act only while limits is true (false here): declared, not found
        assert {d for d in declared[n] if not d.startswith("R0") and d not in LIMITS} <= found[n], n
        # (the applied commands move with their inputs only while limits is false)
        assert bool(found[n] & set(GENERIC)) or not declared[n] or "_applied" in n
    r.free()


# ------------------------------------------------------------------ the equations
#: the actuator-limit parameters (docs/actuators.md)
LIMITS = {"limits", "thrust_min", "thrust_max", "torque_max[1]", "torque_max[2]", "torque_max[3]"}
SATURATING = {"limits": True, "thrust_min": 0.5, "thrust_max": 2.5, "torque_max[1]": 0.8,
              "torque_max[2]": 1.5, "torque_max[3]": 0.3}


def test_saturation_matches_the_python_core(c_plant_fmu):
    """With limits, derivatives and outputs (the applied thrust and torques) against
    PlantCore with the same limits at random states and commands inside and outside the
    box (fltrack/actuators.py, implemented independently in C): the same numbers to
    rounding; the applied values are the clipped commands exactly."""
    r = Inst(c_plant_fmu, "me", "limited")
    values = {**GENERIC, **SATURATING}
    assert r.init(values)[-1] == OK
    core = PlantCore(parameters(**values))
    rng = np.random.default_rng(5)
    applied = ["thrust_applied"] + [f"torque_applied_body[{i}]" for i in (1, 2, 3)]
    clipped = 0
    for _ in range(30):
        x = rng.uniform(-2.0, 2.0, NX)
        u = {n: float(rng.uniform(-4.0, 4.0)) for n in INTERFACE.inputs}
        r.set_x(x)
        r.set(u)
        uu = [u[n] for n in INTERFACE.inputs]
        want = np.array(core.derivatives(0.0, list(x), uu))
        got = r.dx()
        assert np.allclose(got, want, rtol=1e-14, atol=1e-14 * np.abs(want).max()), got - want
        y = dict(zip(INTERFACE.outputs, core.outputs(0.0, list(x), uu)))
        assert r.get(applied) == [y[n] for n in applied]
        box = [(0.5, 2.5), (-0.8, 0.8), (-1.5, 1.5), (-0.3, 0.3)]
        cmd = uu[0:4]
        assert [y[n] for n in applied] == [min(max(c, lo), hi) for c, (lo, hi) in zip(cmd, box)]
        clipped += sum(not lo <= c <= hi for c, (lo, hi) in zip(cmd, box))
    assert clipped > 30   # most draws are outside the box somewhere
    r.free()


def test_derivatives_match_the_python_core(c_plant_fmu):
    """fmi2GetDerivatives against PlantCore.derivatives (eqs. 2-5) at random states and
    inputs with a non-diagonal inertia: the same numbers to rounding (1e-14 relative)."""
    r = Inst(c_plant_fmu, "me", "rhs")
    assert r.init(GENERIC)[-1] == OK
    core = PlantCore(parameters(**GENERIC))
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = rng.uniform(-2.0, 2.0, NX)
        u = {n: float(rng.uniform(-3.0, 3.0)) for n in INTERFACE.inputs}
        r.set_x(x)
        r.set(u)
        want = np.array(core.derivatives(0.0, list(x), [u[n] for n in INTERFACE.inputs]))
        got = r.dx()
        assert np.allclose(got, want, rtol=1e-14, atol=1e-14 * np.abs(want).max()), got - want
    r.free()


def test_physics_torque_free_tumbling_conserves_momentum(c_plant_fmu):
    """No thrust, torque or disturbance, g = 0, spinning near the unstable intermediate axis
    of a non-diagonal inertia for 1000 s (1e5 co-simulation steps of 10 ms): the world
    angular momentum R I Omega and the kinetic energy are invariants of (2), (5) - a wrong
    sign of I Omega x Omega would break the first - and R stays on SO(3).
    The centre of mass, free of force, moves on a straight line.  Measured: max
    |R^T R - I| = 4.4e-16; relative drift of R I Omega 8.9e-10, of the energy 1.4e-9, of
    v_world 3.1e-7, of o from o0 + v0 t 1.6e-7 (RK4's truncation error at Omega dt ~ 0.03,
    not rounding); bounds 1e-14 for SO(3), 1e-7 and 1e-5 for the others."""
    p = {**GENERIC, "g": 0.0, "Omega0_body[1]": 0.05, "Omega0_body[2]": 3.0,
         "Omega0_body[3]": 0.05, "V0_body[1]": 1.0, "V0_body[2]": 2.0, "V0_body[3]": -1.0}
    r = Inst(c_plant_fmu, "cs", "tumble")
    assert r.init(p) == [OK] * (len(p) + 3)
    assert r.set({"thrust": 0.0}) == [OK]
    I = np.array([[2.0, 0.3, -0.2], [0.3, 3.0, 0.1], [-0.2, 0.1, 4.0]])
    names = ([f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
             + [f"Omega_body[{i}]" for i in (1, 2, 3)] + [f"v_world[{i}]" for i in (1, 2, 3)]
             + [f"o_world[{i}]" for i in (1, 2, 3)] + ["orthonormality_error"])

    def invariants():
        v = np.array(r.get(names))
        R, W = v[:9].reshape(3, 3), v[9:12]
        return R @ I @ W, 0.5 * W @ I @ W, v[12:15], v[15:18], v[18]

    L0, E0, vw0, o0, _ = invariants()
    worst = [0.0, 0.0, 0.0]
    h = 0.01
    w2 = []
    for k in range(1, 100001):
        assert r.step(h) == OK
        if k % 100 == 0:
            L, E, vw, o, ortho = invariants()
            w2.append(r.get(["Omega_body[2]"])[0])
            worst = [max(worst[0], np.abs(L - L0).max() / np.linalg.norm(L0)),
                     max(worst[1], abs(E - E0) / E0), max(worst[2], ortho)]
    dv = np.abs(vw - vw0).max() / np.linalg.norm(vw0)
    do = np.abs(o - (o0 + vw0 * r.t)).max() / np.linalg.norm(o)
    print(f"\nmax |R^T R - I| {worst[2]:.2g}, drift of R I Omega {worst[0]:.2g}, "
          f"of the energy {worst[1]:.2g}, of v_world {dv:.2g}, o {do:.2g}")
    assert worst[2] <= 1e-14, worst
    assert worst[0] <= 1e-7 and worst[1] <= 1e-7, worst
    # the centre of mass moves in a straight line (no force): o = o0 + v t
    assert dv < 1e-5 and do < 1e-5
    # the tumbling really happened: Omega_2 changed sign (more than once)
    assert min(w2) < -2.0 and max(w2) > 2.0
    r.free()


# ------------------------------------------------------------------ against the Python plant
def _cs_run(fmu, max_substep):
    ex = EXPERIMENTS["plant"]
    md = read_model_description(str(fmu))
    with contextlib.redirect_stdout(io.StringIO()):
        return simulate_fmu(str(fmu), fmi_type="CoSimulation", start_time=ex["start"],
                            stop_time=ex["stop"], step_size=ex["step"],
                            output_interval=ex["step"],
                            start_values={**ex["parameters"], "max_substep": max_substep},
                            input=input_table("plant")[1], output=outputs_of(md),
                            validate=False)


def _staircase(table):
    """The input table held constant over each interval (duplicate time points: input
    events for fmpy), i.e. co-simulation's zero-order hold."""
    t = table["time"]
    st = np.zeros(2 * len(t) - 1, dtype=table.dtype)
    st["time"][0::2] = t
    st["time"][1::2] = t[1:]
    for n in table.dtype.names[1:]:
        st[n][0::2] = table[n]
        st[n][1::2] = table[n][:-1]
    return st


def _me_run(fmu, rtol):
    ex = EXPERIMENTS["plant"]
    md = read_model_description(str(fmu))
    with contextlib.redirect_stdout(io.StringIO()):
        return simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode",
                            relative_tolerance=rtol, start_time=ex["start"],
                            stop_time=ex["stop"], output_interval=ex["step"],
                            start_values=dict(ex["parameters"]),
                            input=_staircase(input_table("plant")[1]), output=outputs_of(md),
                            validate=False, record_events=False)


def _group_max(a, b, group):
    cols = [n for n in a.dtype.names if n.startswith(group + "[")]
    return max(np.abs(a[n] - b[n]).max() for n in cols)


@pytest.fixture(scope="module")
def python_cs(fmus):
    return {ms: _cs_run(fmus["plant"], ms) for ms in (0.01, 0.005)}


def test_co_simulation_agrees_with_the_python_plant(c_plant_fmu, python_cs):
    """The plant's reference experiment (upside down at (-50, -50, -50) m, thrust
    3 + sin t N, sinusoidal torques, constant disturbances, 10 s at h = 10 ms) in both
    plants' co-simulation: |C - Py| <= 2 (e_C + e_Py) with the Richardson estimates of
    the module docstring, per output group; and below 1e-8 absolutely."""
    c1, c2 = _cs_run(c_plant_fmu, 0.01), _cs_run(c_plant_fmu, 0.005)
    p1, p2 = python_cs[0.01], python_cs[0.005]
    report = {}
    for g in GROUPS:
        diff = _group_max(c1, p1, g)
        bound = 2.0 * 16.0 / 15.0 * (_group_max(c1, c2, g) + _group_max(p1, p2, g))
        report[g] = (diff, bound)
        assert diff <= bound, (g, diff, bound)
        assert diff <= 1e-8, (g, diff)
    print("\n|C - Py| and the derived bound per group:", report)
    # it really moved: upside down, the thrust pushes it down (-130 m in 10 s), and the
    # yaw disturbance turns it by 5 rad
    assert c1["o_world[3]"][-1] < -150.0 and c1["R[3,3]"].max() < -0.9
    assert c1["R[1,2]"].max() > 0.9 and c1["R[1,2]"].min() < -0.9
    assert c1["orthonormality_error"].max() <= 2e-15


def test_model_exchange_agrees_with_the_python_plant(c_plant_fmu, python_cs):
    """CVode (fmpy) on the C plant's model-exchange interface, inputs held over each 10 ms:
    within CVode's estimated error plus the Python plant's of the Python co-simulation."""
    me11, me12 = _me_run(c_plant_fmu, 1e-11), _me_run(c_plant_fmu, 1e-12)
    p1, p2 = python_cs[0.01], python_cs[0.005]
    assert len(me12) == len(p1)
    for g in GROUPS:
        diff = _group_max(me12, p1, g)
        bound = _group_max(me11, me12, g) + 2.0 * 16.0 / 15.0 * _group_max(p1, p2, g)
        assert diff <= bound, (g, diff, bound)
    assert _group_max(me12, p1, "o_world") < 1e-6


# ------------------------------------------------------------------ errors
