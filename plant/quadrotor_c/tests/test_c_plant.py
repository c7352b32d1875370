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
import ctypes
import io
import math
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CoSimulation, fmi2EventInfo,
                       fmi2ModelExchange, fmi2Real, fmi2ValueReference)

from fltrack.master.fmi_log import FmiLogger
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE
from fltrack.build.ref_results import EXPERIMENTS, input_table

OK, ERROR = 0, 3
NX = 18
GROUPS = ("o_world", "R", "v_world", "V_body", "Omega_body")


# ------------------------------------------------------------------ raw instances
class Inst:
    """One instance of the C plant (Model Exchange or Co-Simulation) driven through the raw
    FMI functions: statuses are returned as numbers, logged messages are kept."""

    _unzipped = {}

    def __init__(self, path, kind="cs", name="c_plant", logging=True, guid=None):
        path = str(path)
        self.md = read_model_description(path)
        if path not in Inst._unzipped:
            Inst._unzipped[path] = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.kind = kind
        self.name = name
        self.logger = FmiLogger()
        cls = FMU2Model if kind == "me" else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=Inst._unzipped[path],
                       modelIdentifier="c_plant", instanceName=name)
        self.f = self.fmu._functions
        self.logger.ensure()
        self.c = self.f["fmi2Instantiate"](
            name.encode(), fmi2ModelExchange if kind == "me" else fmi2CoSimulation,
            (guid or self.md.guid).encode(), b"file:///nonexistent",
            ctypes.byref(self.logger.callbacks), 0, int(logging))
        self.fmu.component = self.c
        self.t = 0.0

    def messages(self):
        return [m for _, m in self.logger.messages(self.name, "warning")]

    def vr(self, names):
        return (fmi2ValueReference * len(names))(*[self.vars[n].valueReference for n in names])

    def set(self, values):
        """Set each value by name (one call each; the Boolean limits through
        fmi2SetBoolean); returns the statuses."""
        return [self.f["fmi2SetBoolean"](self.c, self.vr([n]), 1, (ctypes.c_int * 1)(int(v)))
                if self.vars[n].type == "Boolean" else
                self.f["fmi2SetReal"](self.c, self.vr([n]), 1, (fmi2Real * 1)(float(v)))
                for n, v in values.items()]

    def get(self, names):
        vals = (fmi2Real * len(names))()
        st = self.f["fmi2GetReal"](self.c, self.vr(names), len(names), vals)
        assert st == OK, (st, self.messages())
        return list(vals)

    def init(self, params=None, start=0.0):
        st = [self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start, 0, 0.0)]
        self.t = start
        st += self.set(params or {})
        st.append(self.f["fmi2EnterInitializationMode"](self.c))
        st.append(self.f["fmi2ExitInitializationMode"](self.c))
        if self.kind == "me" and st[-1] == OK:
            info = fmi2EventInfo()
            st.append(self.f["fmi2NewDiscreteStates"](self.c, ctypes.byref(info)))
            st.append(self.f["fmi2EnterContinuousTimeMode"](self.c))
        return st

    def step(self, h):
        st = self.f["fmi2DoStep"](self.c, self.t, h, 1)
        if st == OK:
            self.t += h
        return st

    def set_x(self, x):
        return self.f["fmi2SetContinuousStates"](self.c, (fmi2Real * NX)(*x), NX)

    def dx(self):
        d = (fmi2Real * NX)()
        st = self.f["fmi2GetDerivatives"](self.c, d, NX)
        assert st == OK, (st, self.messages())
        return np.array(d)

    def free(self):
        if self.c:
            self.f["fmi2Terminate"](self.c)
            self.f["fmi2FreeInstance"](self.c)
            self.c = None


def outputs_of(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def parameters(**over):
    """All plant parameters (contract defaults) with overrides, for PlantCore."""
    p = {v.name: v.start for v in INTERFACE.variables if v.causality == "parameter"}
    p.update(over)
    return p


def rotation(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


GENERIC = {"M": 1.7, "g": 9.81, "I[1,1]": 2.0, "I[2,2]": 3.0, "I[3,3]": 4.0, "I[1,2]": 0.3,
           "I[1,3]": -0.2, "I[2,3]": 0.1, "max_substep": 0.01,
           **{f"R0[{i + 1},{j + 1}]": float(rotation((1, -2, 0.5), 0.7)[i, j])
              for i in range(3) for j in range(3)},
           "o0_world[1]": 1.0, "o0_world[2]": -2.0, "o0_world[3]": 3.0,
           "V0_body[1]": 0.4, "V0_body[2]": -0.5, "V0_body[3]": 0.6,
           "Omega0_body[1]": 0.7, "Omega0_body[2]": -0.8, "Omega0_body[3]": 0.9}


# ------------------------------------------------------------------ the contract
def _value(start, kind):
    """A start attribute as a number (a Boolean's 'true'/'false' as a bool), None if none."""
    if start is None:
        return None
    return start in ("true", "1") if kind == "Boolean" else float(start)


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
        start = _value(c.start, c.type)
        assert start == v.start == _value(p.start, p.type), v.name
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
def _errors(r):
    return " | ".join(r.messages())


@pytest.mark.parametrize("values, words", [
    ({"M": -1.0}, ["parameter 'M' = -1 kg is invalid", "mass must be > 0"]),
    ({"M": 0.0}, ["parameter 'M' = 0 kg is invalid"]),
    ({"I[1,2]": 5.0}, ["parameter 'I' = [[1, 5, 0], [5, 1, 0], [0, 0, 2]] kg.m2 is invalid",
                       "not positive definite", "pivot 2"]),
    ({"I[3,3]": -2.0}, ["parameter 'I'", "pivot 3 = -2"]),
    ({"R0[1,1]": 0.5}, ["parameter 'R0' = [[0.5, 0, 0], [0, 1, 0], [0, 0, 1]] is invalid",
                        "max |R0^T R0 - I| = 0.75 > 1e-06"]),
    ({"R0[3,3]": -1.0}, ["parameter 'R0'", "det R0 = -1, a reflection"]),
    ({"max_substep": 0.0}, ["parameter 'max_substep' = 0 s is invalid", "must be > 0"]),
    ({"thrust_max": 0.0}, ["parameter 'thrust_max' = 0 N is invalid",
                           "must be > thrust_min = 0 N"]),
    ({"limits": True, "torque_max[2]": -1.0}, ["parameter 'torque_max[2]' = -1 N.m is invalid",
                                               "must be > 0"]),
])
def test_bad_parameters_fail_initialization_with_a_message(c_plant_fmu, values, words):
    for kind in ("cs", "me"):
        r = Inst(c_plant_fmu, kind, f"bad_{kind}")
        st = r.init(values)
        assert st[-1] == ERROR and st[:-1] == [OK] * (len(st) - 1), st
        msg = _errors(r)
        assert all(w in msg for w in words), msg
        assert "fmi2ExitInitializationMode: 1 invalid parameter value" in msg
        if kind == "cs":
            assert r.step(0.01) == ERROR        # the instance is in the error state
        r.free()


def test_bad_mass_stops_simulate_fmu_and_the_master(c_plant_fmu):
    for kind in ("CoSimulation", "ModelExchange"):
        log = io.StringIO()
        with contextlib.redirect_stdout(log), pytest.raises(Exception) as exc:
            simulate_fmu(str(c_plant_fmu), fmi_type=kind, stop_time=0.1,
                         start_values={"M": -1.0})
        assert "fmi2ExitInitializationMode" in str(exc.value)


def test_non_finite_parameter_is_refused_by_the_setter(c_plant_fmu):
    r = Inst(c_plant_fmu, "cs", "nan_param")
    assert r.set({"g": math.inf}) == [ERROR]
    assert "fmi2SetReal: parameter 'g' = inf is not finite (value rejected)" in _errors(r)
    r.free()


def test_non_finite_input_names_input_and_time(c_plant_fmu):
    r = Inst(c_plant_fmu, "cs", "nan_input")
    assert r.init() == [OK] * 3
    for _ in range(3):
        assert r.step(0.01) == OK
    before = r.get(["o_world[3]", "Omega_body[1]"])
    assert r.set({"torque_body[2]": math.nan}) == [ERROR]
    assert ("fmi2SetReal: input 'torque_body[2]' = nan at t = 0.03 s is not finite "
            "(value rejected)") in _errors(r)
    assert r.get(["o_world[3]", "Omega_body[1]", "torque_body[2]"]) == before + [0.0]
    assert r.step(0.01) == ERROR
    r.free()
    m = Inst(c_plant_fmu, "me", "nan_input_me")
    assert m.init()[-1] == OK
    assert m.set({"thrust": -math.inf}) == [ERROR]
    assert "input 'thrust' = -inf at t = 0 s is not finite" in _errors(m)
    m.free()


def test_diverging_state_is_an_error_and_the_state_is_kept(c_plant_fmu):
    r = Inst(c_plant_fmu, "cs", "diverge")
    assert r.init({"max_substep": 0.1}) == [OK] * 4
    assert r.step(0.5) == OK
    assert r.set({"torque_body[1]": 1e300, "torque_body[2]": 1e300}) == [OK, OK]
    before = r.get(["Omega_body[1]", "o_world[3]"])
    assert r.step(1.0) == ERROR
    msg = _errors(r)
    assert ("fmi2DoStep: the vehicle state became non-finite in the step from t = 0.5 s "
            "with h = 1 s (10 substeps of 0.1 s)") in msg, msg
    assert r.get(["Omega_body[1]", "o_world[3]"]) == before
    r.free()


def test_wrong_use_is_refused_with_a_message(c_plant_fmu):
    r = Inst(c_plant_fmu, "cs", "misuse")
    assert r.init() == [OK] * 3
    assert r.set({"M": 3.0}) == [ERROR]
    assert "parameter 'M' is fixed" in _errors(r)
    r.free()
    r = Inst(c_plant_fmu, "cs", "misuse2")
    r.init()
    assert r.set({"o_world[1]": 3.0}) == [ERROR]
    assert "'o_world[1]' is an output and cannot be set" in _errors(r)
    r.free()
    r = Inst(c_plant_fmu, "cs", "misuse3")
    r.init()
    assert r.step(0.0) == ERROR
    assert "communication step size must be > 0 s" in _errors(r)
    r.free()
    r = Inst(c_plant_fmu, "cs", "misuse4")
    r.init()
    assert r.f["fmi2DoStep"](r.c, 1.0, 0.01, 1) == ERROR
    assert "currentCommunicationPoint = 1 s, but the instance is at t = 0 s" in _errors(r)
    r.free()
    r = Inst(c_plant_fmu, "me", "misuse5")
    r.init()
    do_step = r.fmu.dll.fmi2DoStep      # fmpy loads only the ME functions for ME
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert do_step(r.c, 0.0, 0.01, 1) == ERROR
    assert "this instance is Model Exchange, not Co-Simulation" in _errors(r)
    r.free()


def test_wrong_guid_and_percent_signs(c_plant_fmu):
    """A '%' in a message (here from the GUID and a category name) reaches the host
    literally: messages are passed as the argument of a "%s" format."""
    r = Inst(c_plant_fmu, "cs", "guid", guid="{%s%n%d}")
    assert not r.c
    assert any("GUID {%s%n%d} does not match" in m for m in r.messages()), r.messages()
    r = Inst(c_plant_fmu, "cs", "category")
    cats = (ctypes.c_char_p * 1)(b"log%s%n")
    assert r.f["fmi2SetDebugLogging"](r.c, 1, 1, cats) == ERROR
    assert "unknown log category 'log%s%n'" in _errors(r)
    r.free()


def test_logging_follows_logging_on_and_set_debug_logging(c_plant_fmu):
    r = Inst(c_plant_fmu, "cs", "quiet", logging=False)
    assert r.init({"M": -1.0})[-1] == ERROR
    assert r.messages() == []                      # loggingOn = false: nothing logged
    r.free()
    r = Inst(c_plant_fmu, "cs", "loud", logging=False)
    cats = (ctypes.c_char_p * 1)(b"logStatusError")
    assert r.f["fmi2SetDebugLogging"](r.c, 1, 1, cats) == OK
    assert r.init({"M": -1.0})[-1] == ERROR
    assert any("parameter 'M'" in m for m in r.messages())
    r.free()
    r = Inst(c_plant_fmu, "cs", "off")
    assert r.f["fmi2SetDebugLogging"](r.c, 0, 0, None) == OK
    assert r.init({"M": -1.0})[-1] == ERROR
    assert r.messages() == []
    r.free()


# ------------------------------------------------------------------ instances and state
def _trajectory(r, n, h=0.01, names=("o_world[1]", "o_world[3]", "R[1,2]", "Omega_body[2]")):
    out = []
    for _ in range(n):
        assert r.step(h) == OK
        out.append(r.get(list(names)))
    return out


def test_instances_are_independent(c_plant_fmu):
    """Two Co-Simulation instances with different parameters and inputs stepped in
    alternation, and a Model Exchange instance alive beside them, give bit for bit what
    each gives alone."""
    pa = {"M": 2.0, "R0[2,2]": -1.0, "R0[3,3]": -1.0}
    pb = {"M": 0.5, "I[1,2]": 0.2, "Omega0_body[1]": 1.0}
    ua, ub = {"thrust": 3.0, "torque_body[1]": 0.1}, {"thrust": 0.2, "dist_accel_world[1]": 1.0}

    def alone(p, u, name):
        r = Inst(c_plant_fmu, "cs", name)
        r.init(p)
        r.set(u)
        out = _trajectory(r, 200)
        r.free()
        return out

    want_a, want_b = alone(pa, ua, "a0"), alone(pb, ub, "b0")
    a, b = Inst(c_plant_fmu, "cs", "a"), Inst(c_plant_fmu, "cs", "b")
    m = Inst(c_plant_fmu, "me", "m")
    a.init(pa)
    m.init(pb)
    b.init(pb)
    a.set(ua)
    b.set(ub)
    m.set_x(np.ones(NX))
    got_a, got_b = [], []
    for _ in range(200):
        got_a += _trajectory(a, 1)
        m.dx()
        got_b += _trajectory(b, 1)
    assert got_a == want_a and got_b == want_b
    for r in (a, b, m):
        r.free()


def test_fmu_state_replay_is_bit_identical(c_plant_fmu):
    """fmi2GetFMUstate/SetFMUstate and Serialize/DeSerialize (into another instance):
    replaying from a saved state repeats the run bit for bit; fmi2Reset gives a fresh
    instance."""
    p = {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "M": 2.0}
    r = Inst(c_plant_fmu, "cs", "state")
    r.init(p)
    r.set({"thrust": 3.0, "torque_body[2]": 0.3})
    _trajectory(r, 50)
    state = r.fmu.getFMUstate()
    blob = r.fmu.serializeFMUstate(state)
    t0 = r.t
    first = _trajectory(r, 100)
    r.fmu.setFMUstate(state)
    r.t = t0
    assert _trajectory(r, 100) == first
    other = Inst(c_plant_fmu, "cs", "other")
    other.init()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    other.t = t0
    assert _trajectory(other, 100) == first
    assert other.get(["M", "thrust"]) == [2.0, 3.0]
    r.fmu.freeFMUstate(state)
    # a garbled blob is refused
    bad = bytes([blob[0] ^ 1]) + blob[1:]
    buf = (ctypes.c_char * len(bad)).from_buffer_copy(bad)
    assert r.f["fmi2DeSerializeFMUstate"](r.c, buf, len(bad), ctypes.byref(ctypes.c_void_p())) == ERROR
    assert "not a serialized state of this FMU" in _errors(r)
    # reset: as new
    assert r.f["fmi2Reset"](r.c) == OK
    r.init(p)
    r.set({"thrust": 3.0, "torque_body[2]": 0.3})
    fresh = Inst(c_plant_fmu, "cs", "fresh")
    fresh.init(p)
    fresh.set({"thrust": 3.0, "torque_body[2]": 0.3})
    assert _trajectory(r, 60) == _trajectory(fresh, 60)
    for x in (r, other, fresh):
        x.free()


def test_variable_step_sizes_and_substeps(c_plant_fmu):
    """One step of 0.07 s with max_substep 0.01 is 7 substeps (not 8: the ceil allows for
    rounding of 0.07/0.01), i.e. the same as 7 steps of 0.01 s to rounding; the step size
    may change from step to step."""
    a, b = Inst(c_plant_fmu, "cs", "one"), Inst(c_plant_fmu, "cs", "seven")
    p = {"Omega0_body[1]": 2.0, "V0_body[3]": 1.0}
    a.init(p)
    b.init(p)
    assert a.step(0.07) == OK
    for _ in range(7):
        assert b.step(0.01) == OK
    names = ["o_world[1]", "o_world[2]", "R[2,3]", "Omega_body[2]"]
    assert np.allclose(a.get(names), b.get(names), rtol=0, atol=1e-14)
    for h in (0.003, 0.02, 0.0101):
        assert a.step(h) == OK
    a.free()
    b.free()


# ------------------------------------------------------------------ a host without Python
def test_runs_in_the_plain_c_host_without_python(c_plant_fmu, tmp_path):
    """fltrack/toolchains/c/fmi2_host.c, no LD_PRELOAD, no -p, an empty environment (no PATH, PYTHONHOME,
    PYTHONPATH): exit 0, and the CSV equals the same FMU stepped from Python with the same
    calls bit for bit (the host prints floats as repr() does)."""
    from fltrack.toolchains.c_host import compile_host, run_host, write_single_plan
    from fltrack.build.ref_results import read_csv
    from fltrack.ssp import Parameter
    ex = EXPERIMENTS["plant"]
    u = {"thrust": 3.0, "torque_body[1]": 0.2, "dist_accel_world[1]": 0.5}
    values = {**ex["parameters"], **u}
    host = compile_host(tmp_path / "host")
    plan = write_single_plan(c_plant_fmu, tmp_path / "c.plan", tmp_path / "unzipped", stop=2.0,
                             step=0.01,
                             parameters=[(n, Parameter("Real", v)) for n, v in values.items()])
    run = run_host(host, plan, tmp_path / "c.csv", setup="none", env={})
    assert run.returncode == 0, run.stderr
    assert run.env == {}
    assert "error" not in run.stderr.lower() and "[c_plant]" not in run.stderr, run.stderr
    got = read_csv(run.csv_path)
    assert len(got) == 201 and got["time"][-1] == 2.0
    r = Inst(c_plant_fmu, "cs", "in_python")
    assert r.init(values) == [OK] * (len(values) + 3)
    outs = outputs_of(r.md)
    want = [r.get(outs)] + [r.get(outs) for _ in range(200) if r.step(0.01) == OK]
    r.free()
    for k, n in enumerate(outs):
        assert np.array_equal(got[f"c_plant.{n}"], [w[k] for w in want]), n
    assert got["c_plant.R[3,3]"][0] == -1.0 and got["c_plant.o_world[3]"][-1] != -50.0


def test_c_host_reports_the_fmus_error(c_plant_fmu, tmp_path):
    from fltrack.toolchains.c_host import compile_host, run_host, write_single_plan
    from fltrack.ssp import Parameter
    host = compile_host(tmp_path / "host")
    plan = write_single_plan(c_plant_fmu, tmp_path / "bad.plan", tmp_path / "unzipped",
                             parameters=[("M", Parameter("Real", -1.0))])
    run = run_host(host, plan, tmp_path / "bad.csv", setup="none", env={})
    assert run.returncode == 1, run.stderr
    assert "parameter 'M' = -1 kg is invalid: the mass must be > 0" in run.stderr
    assert "fmi2_host: component 'c_plant': fmi2ExitInitializationMode returned error" in run.stderr
