"""The independent C plant (plant/quadrotor_c/, fmus/c_plant.fmu): its errors and refusals,
logging, independent instances, FMU-state replay, variable steps, and the plain C host
(the contract, compliance and the agreement with the Python plant: test_c_plant.py)."""
import contextlib
import ctypes
import io
import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from fltrack.build.ref_results import EXPERIMENTS
from c_plant_testlib import ERROR, NX, OK, Inst, outputs_of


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
