"""The compiled exosystem (fmus/compiled/exosystem.fmu, generated from ExosystemCore by
fltrack.build.compiled; docs/compiled.md) against the Python core it was generated from and
the Python FMU: every reference kind, the formation follower with its observer, a turning
frame and a moving offset, the exact step mode (leader, static attitude and offset), the
parameter checks, the Integer parameter, FMU states, directional derivatives."""
import math
import random
import zlib
from xml.etree import ElementTree as ET

import pytest

from fltrack.exosystem import references as refs
from fltrack.exosystem.core import N_STATES, ROT, ExosystemCore
from fltrack.exosystem.interface import INTERFACE, N_PORTS, PORT_SIZE
from fltrack.geometry import exp_so3
from fltrack.testing import (FmuRunner, core_parameter_message, assert_needs_only_libc_and_libm,
                             directional_derivative_gap, model_exchange_evaluation,
                             model_exchange_instance,
                             serialized_state_replay)

OK, DISCARD, ERROR = 0, 2, 3
NAME = INTERFACE.model_name
NU = len(INTERFACE.inputs)
#: the agreement asked for (relative to max(1, |value|)); measured: 0 (bit-identical) in
#: every case below
REL_TOL = 1e-12
MOVING = {"br1[1]": 3.0, "br1[3]": -1.0, "br_t0": 0.02, "br_duration": 0.1}
TURNING = {"Rr_rate": 0.3, "Rr_axis[1]": 1.0, "IV[1,1]": 2.0, "IV[1,2]": 0.1}
FOLLOWER = {"leader": False, "kappa": 0.7, "nbr1_weight": 1.0, "nbr3_weight": 0.5,
            "nbr4_weight": 2.0, "nbr6_weight": 0.25}
MOVING_START = {"OmegaV0_body[1]": 0.4, "OmegaV0_body[3]": -0.2, "TV0_body[2]": 0.1,
                "bV0[1]": 0.5, "bV0_rate[2]": -0.3, "oV0_world[1]": 2.0, "VV0_world[3]": 1.0}
CASES = {}
for _kind, _name in refs.KINDS.items():
    CASES[_name] = {"reference": _kind}  # a leader with static attitude and offset: exact
    CASES[f"{_name}, turning frame, moving offset"] = {"reference": _kind, **MOVING, **TURNING}
CASES["circle, moving start (attitude and offset not static)"] = {"reference": refs.CIRCLE,
                                                                  **MOVING_START}
CASES["follower"] = {"reference": refs.CIRCLE, **FOLLOWER}
CASES["follower, turning frame, moving offset"] = {"reference": refs.FIGURE8, **FOLLOWER,
                                                   **MOVING, **TURNING}
CASES["helix follower, moving start"] = {"reference": refs.HELIX, **FOLLOWER, **MOVING_START,
                                         "gen0_c[1]": 1.0, "gen0_x1[2]": 3.0}

# the planar mode (dimension = 2): the same equations, the external reference's z inputs
# (random below) not read
PLANAR = {"dimension": 2, "reference": refs.FIGURE8}
CASES["planar figure8, turning frame, moving offset"] = {
    **PLANAR, "Rr_rate": 0.3, "br1[1]": 3.0, "br1[2]": -1.0, "br_t0": 0.02, "br_duration": 0.1,
    "OmegaV0_body[3]": -0.2, "IV[1,1]": 2.0, "IV[1,2]": 0.1}
CASES["planar external"] = {**PLANAR, "reference": refs.EXTERNAL}
CASES["planar circle follower"] = {**PLANAR, "reference": refs.HELIX, "ref_climb_rate": 0.0,
                                   **FOLLOWER}


def rel_diff(a, b):
    return max(abs(x - y) / max(1.0, abs(y)) for x, y in zip(a, b))


def params(what):
    return dict(INTERFACE.start_values(), **CASES[what])


def random_inputs(rng, t):
    """External reference inputs and neighbour ports: stamps equal (grouped) and not."""
    u = [rng.uniform(-2, 2) for _ in range(NU)]
    for k in range(N_PORTS):
        u[9 + k * PORT_SIZE] = rng.choice((t, t, t - 0.01, 0.5))
    return u


@pytest.mark.parametrize("what", list(CASES))
def test_steps_agree_with_the_core(compiled_exosystem_fmu, what):
    """The outputs at initialization and after 8 doSteps (h = 10 ms, 50 ms, 13.7 ms and, in
    the exact mode, 0.7 s and 40 s: one exact step each) with new random inputs each time,
    against ExosystemCore.step/outputs from the same state and inputs."""
    p = params(what)
    core = ExosystemCore(p)
    rng = random.Random(zlib.crc32(what.encode()))
    r = FmuRunner(compiled_exosystem_fmu, "step")
    assert r.init(**CASES[what]) == [OK] * (3 + len(CASES[what]))
    x, t = core.initial_state(), 0.0
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    got, want = r.get(*INTERFACE.outputs), core.outputs(t, x, u)
    worst, differing = rel_diff(got, want), sum(a != b for a, b in zip(got, want))
    steps = (0.01, 0.05, 0.0137) + ((0.7, 40.0) if core.exact else ())
    for _ in range(8):
        u = random_inputs(rng, t)
        assert r.set_many(dict(zip(INTERFACE.inputs, u))) == [OK] * NU
        h = rng.choice(steps)
        x = core.step(t, h, x, u)
        assert r.step(h) == OK, r.messages()
        t += h
        got, want = r.get(*INTERFACE.outputs), core.outputs(t, x, u)
        worst = max(worst, rel_diff(got, want))
        differing += sum(a != b for a, b in zip(got, want))
    r.free()
    print(f"{what} (exact step: {core.exact}): max relative difference {worst:.3g}, "
          f"{differing} values differ")
    assert worst <= REL_TOL


@pytest.mark.parametrize("what", list(CASES))
def test_model_exchange_derivatives_and_outputs_agree_with_the_core(compiled_exosystem_fmu,
                                                                     what):
    """ME at 10 random states (also where the core's static parts are not at rest: the
    static shortcut's zeros must be the compiled ones too) and inputs."""
    from fmpy.fmi2 import fmi2Real
    p = params(what)
    md, m, vr = model_exchange_instance(compiled_exosystem_fmu, "me", CASES[what])
    core = ExosystemCore(p)
    n = N_STATES
    x = (fmi2Real * n)()
    m.getContinuousStates(x, n)
    assert list(x) == core.initial_state()
    rng = random.Random(zlib.crc32(what.encode()) + 1)
    worst = 0.0
    for _ in range(10):
        xs = [rng.uniform(-2, 2) for _ in range(n)]
        xs[ROT:ROT + 9] = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
        t = rng.choice((0.0, 0.05, 0.3, 2.0))
        u = random_inputs(rng, t)
        dx, y = model_exchange_evaluation(m, vr, INTERFACE, t, xs, u)
        worst = max(worst, rel_diff(dx, core.derivatives(t, xs, u)),
                    rel_diff(y, core.outputs(t, xs, u)))
    m.terminate()
    m.freeInstance()
    print(f"ME, {what}: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_model_description_variables_are_the_python_fmus(fmus, compiled_exosystem_fmu):
    """Every ScalarVariable of the Python FMU (fmus/exosystem.fmu) is in the compiled one,
    element for element (name, value reference, causality, type, start, unit, description),
    in the same order; the compiled one adds the states and their derivatives after."""
    import zipfile

    def variables(fmu):
        with zipfile.ZipFile(fmu) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
        out = []
        for v in root.find("ModelVariables"):
            v.tail = None  # the indentation after the element
            out.append(ET.tostring(v))
        return out

    py, cc = variables(fmus["exosystem"]), variables(compiled_exosystem_fmu)
    assert len(py) == len(INTERFACE.variables)
    assert cc[:len(py)] == py
    assert len(cc) == len(py) + 2 * N_STATES
    assert b'name="reference"' in py[INTERFACE.index["reference"]]


def test_the_binary_needs_only_libc_and_libm(compiled_exosystem_fmu, tmp_path):
    assert_needs_only_libc_and_libm(compiled_exosystem_fmu, "binaries/linux64/fltrack_exosystem_compiled.so", tmp_path)


def test_validate_fmu_is_clean(compiled_exosystem_fmu):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(compiled_exosystem_fmu)) == []


FOLLOWS = {"leader": False, "nbr1_weight": 1.0}
BAD = [{"k1": -1.0}, {"kp": 0.0}, {"kR": -0.0}, {"kW": -2e-9}, {"k2": math.inf},
       {"gen0_c[1]": math.nan}, {"IV[1,2]": 5.0}, {"IV[3,3]": -1.0},
       {"reference": 0}, {"reference": 7}, {"reference": -3},
       {"ref_radius": -1.0}, {"ref_radius": -1e-300},
       {"Rr0[1,1]": 0.5}, {"Rr0[1,1]": -1.0, "Rr0[2,2]": -1.0, "Rr0[3,3]": -1.0},
       {"Rr_rate": 0.3, "Rr_axis[3]": 0.0}, {"Rr_rate": -1e-9, "Rr_axis[3]": 0.0},
       {"br_duration": -1.0}, {"br1[2]": 1.0}, {"br1[3]": -1e-12, "br_duration": 0.0},
       {"nbr3_weight": -0.5}, {"nbr2_weight": -1.0, "nbr5_weight": -2.0},
       {"nbr2_weight": 1.0}, {"nbr6_weight": 1e-9, "nbr4_weight": 3.0},
       {"leader": False}, {**FOLLOWS, "kappa": 0.0}, {**FOLLOWS, "kappa": -1.5},
       {**FOLLOWS, "kappa": math.nan}, {**FOLLOWS, "reference": refs.EXTERNAL},
       {**FOLLOWS, "nbr1_weight": -1.0},
       {"RV0[1,2]": 1e-3}, {"RV0[1,1]": -1.0, "RV0[2,2]": -1.0, "RV0[3,3]": -1.0},
       {"max_substep": 0.0}, {"max_substep": -123456.789},
       {"dimension": 1}, {"dimension": 2}, {**PLANAR, "reference": refs.HELIX},
       {**PLANAR, "oV0_world[3]": 1.0}, {**PLANAR, "gen0_y2[3]": -1e-300},
       {**PLANAR, "TV0_body[2]": 0.5}, {**PLANAR, "Rr_rate": 0.1, "Rr_axis[2]": 1.0},
       {**PLANAR, "RV0[1,1]": -1.0, "RV0[3,3]": -1.0}, {**PLANAR, "IV[2,3]": 0.1}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_and_the_python_fmus_messages(fmus, compiled_exosystem_fmu,
                                                                    bad):
    """The core's ParameterError message, logged at fmi2Error by both FMUs, then
    `cannot step: <it>` at the first doStep -- the same messages with the same logged
    status (a non-finite value: the Python FMU's runtime refuses it when it is set, with
    its own message; the compiled FMU gives the core's, as the compiled plant does).  The returns differ as documented (docs/compiled.md): the compiled FMU's
    fmi2ExitInitializationMode and doStep return fmi2Error, the Python FMU (pythonfmu's
    binary) fmi2OK and fmi2Discard."""
    want = core_parameter_message(ExosystemCore, dict(INTERFACE.start_values(), **bad))
    seen = {}
    for kind, fmu, statuses in (("compiled", compiled_exosystem_fmu, (ERROR, ERROR)),
                                ("python", fmus["exosystem"], (OK, DISCARD))):
        r = FmuRunner(fmu, "bad")
        st = r.init(**bad)
        assert st[:-1] == [OK] * (len(st) - 1)
        assert (st[-1], r.step(0.01)) == statuses
        seen[kind] = r.messages("warning")
        r.free()
    assert seen["compiled"] == [("error", want), ("error", f"{NAME}: cannot step: {want}")]
    nonfinite = [(n, v) for n, v in bad.items() if not math.isfinite(v)]
    if nonfinite:  # the Python FMU's runtime refuses it at the set, in its own words
        n, v = nonfinite[0]
        want = f"{NAME}: parameter '{n}' = {v!r} is not finite"
        assert seen["python"][0] == ("error", want)
    else:
        assert seen["python"] == seen["compiled"]


def test_a_check_under_the_other_leader_value_is_not_made(compiled_exosystem_fmu):
    """The leader's check (no neighbour) is not made for a follower and the follower's
    (kappa > 0, a neighbour, no external reference) not for the leader."""
    for extra in ({"kappa": 0.0, "reference": refs.EXTERNAL},
                  {**FOLLOWS, "nbr2_weight": 3.0}):
        ExosystemCore(dict(INTERFACE.start_values(), **extra))
        r = FmuRunner(compiled_exosystem_fmu, "other")
        assert r.init(**extra) == [OK] * (3 + len(extra)), r.messages()
        assert r.step(0.01) == OK
        r.free()


def test_the_integer_parameter(compiled_exosystem_fmu):
    """reference is an Integer: fmi2SetInteger/fmi2GetInteger before initialization (fixed
    after it), refused by the Real functions, and a Real is refused by the Integer ones."""
    from fmpy.fmi2 import fmi2Integer, fmi2Real, fmi2ValueReference
    r = FmuRunner(compiled_exosystem_fmu, "integer")
    f, c = r.f, r.c
    vr = INTERFACE.index["reference"]
    one = (fmi2ValueReference * 1)(vr)
    val = (fmi2Integer * 1)()
    assert f["fmi2GetInteger"](c, one, 1, val) == OK and val[0] == 1  # the start value
    assert r.set(reference=refs.FIGURE8) == [OK]
    assert f["fmi2GetInteger"](c, one, 1, val) == OK and val[0] == refs.FIGURE8
    assert f["fmi2SetReal"](c, one, 1, (fmi2Real * 1)(2.0)) == ERROR
    assert f["fmi2GetReal"](c, one, 1, (fmi2Real * 1)()) == ERROR
    kappa = (fmi2ValueReference * 1)(INTERFACE.index["kappa"])
    assert f["fmi2SetInteger"](c, kappa, 1, (fmi2Integer * 1)(2)) == ERROR
    assert r.init() == [OK] * 3
    assert r.set(reference=refs.HOVER) == [ERROR]
    assert f["fmi2GetInteger"](c, one, 1, val) == OK and val[0] == refs.FIGURE8
    assert [m for _, m in r.messages("error")] == [
        f"{NAME}: fmi2SetReal: 'reference' is an Integer",
        f"{NAME}: fmi2GetReal: value reference {vr} is not a variable of this FMU",
        f"{NAME}: fmi2SetInteger: value reference {INTERFACE.index['kappa']} is not a "
        "variable of this FMU",
        f"{NAME}: fmi2SetInteger: parameter 'reference' is fixed and cannot be changed after "
        "initialization"]
    core = ExosystemCore(dict(INTERFACE.start_values(), reference=refs.FIGURE8))
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    assert r.step(0.01) == OK
    assert r.get(*INTERFACE.outputs) == core.outputs(0.01, core.step(0.0, 0.01,
                                                                    core.initial_state(), u), u)
    r.free()


@pytest.mark.parametrize("what", ["circle", "follower, turning frame, moving offset"])
def test_fmu_state_round_trip_is_bit_identical(compiled_exosystem_fmu, what):
    """Replay from a saved and serialized FMU state is bit-identical, in the exact step mode
    (its per-step-size cache is in the state) and the numerical one."""
    r = FmuRunner(compiled_exosystem_fmu, "state")
    r.init(**CASES[what])
    r.set_many(dict(zip(INTERFACE.inputs, random_inputs(random.Random(3), 0.0))))
    after, replayed = serialized_state_replay(r, INTERFACE.outputs)
    assert replayed == after
    r.free()


def test_an_exact_step_beyond_the_compiled_range_is_refused(compiled_exosystem_fmu):
    """The compiled exp(A h) scales |A h| by at most 2^-64 (integrators.TRACED_SQUARINGS):
    beyond |A h| = 2^62 the exact step is refused with fmi2Error and a message (the Python
    core's loop has no bound); the instance can still step within the range."""
    r = FmuRunner(compiled_exosystem_fmu, "range")
    assert r.init() == [OK] * 3
    assert r.step(1e18) == ERROR  # |A h| = 20 * 1e18 > 2^62 = 4.6e18
    assert [m for _, m in r.messages("error")] == [
        f"{NAME}: cannot make the exact step from t = 0 s with h = 1e+18 s: |A h| is beyond "
        "the range of the compiled exp(A h) (2^62)"]
    assert r.step(1e17) == OK
    r.free()


def test_directional_derivatives_agree_with_finite_differences_of_the_core(
        compiled_exosystem_fmu):
    """fmi2GetDirectionalDerivative of the derivatives and outputs with respect to the
    states and inputs (the follower with a turning frame, a moving offset and an
    anisotropic I_V: every part of the equations active, the neighbours' stamps in two
    groups) against central differences of ExosystemCore (step 1e-6, bound 1e-6 relative
    to max(1, |entry|)), and d(target_pos)/d(vs_pos) = I exactly (through x.oV_world)."""
    from fmpy.fmi2 import fmi2Real
    what = "follower, turning frame, moving offset"
    # a 2 s transition (b_r's 4th derivative ~1e2, not ~1e6: central differences' rounding)
    extra = {**CASES[what], "br_t0": 0.0, "br_duration": 2.0}
    p = dict(INTERFACE.start_values(), **extra)
    md, m, vr = model_exchange_instance(compiled_exosystem_fmu, "jac", extra)
    assert md.modelExchange.providesDirectionalDerivative
    assert md.coSimulation.providesDirectionalDerivative
    core = ExosystemCore(p)
    rng = random.Random(11)
    n = N_STATES
    xs = [xi + rng.uniform(-0.3, 0.3) for xi in core.initial_state()]
    xs[ROT:ROT + 9] = exp_so3((0.3, -0.2, 0.5))
    t = 0.07  # within the offset's transition
    u = random_inputs(rng, t)
    for k in range(N_PORTS):
        u[9 + k * PORT_SIZE] = (0.05, 0.06)[k % 2]
    m.setTime(t)
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    m.setReal([vr[k] for k in INTERFACE.inputs], u)
    states = [v.name for v in md.modelVariables if v.name.startswith("x.")]
    assert len(states) == n
    unknowns = [vr[f"der({s})"] for s in states] + [vr[k] for k in INTERFACE.outputs]
    knowns = [vr[s] for s in states] + [vr[k] for k in INTERFACE.inputs]

    def f(z):
        return core.derivatives(t, z[:n], z[n:]) + core.outputs(t, z[:n], z[n:])

    worst = directional_derivative_gap(m, unknowns, knowns, f, xs + u, 1e-6, True)
    print(f"directional derivatives ({len(unknowns)} x {len(knowns)}) vs central "
          f"differences: max relative difference {worst:.3g}")
    assert worst <= 1e-6
    d = m.getDirectionalDerivative([vr[f"target_pos[{i}]"] for i in (1, 2, 3)],
                                   [vr["x.oV_world[1]"]], [1.0])
    assert list(d) == [1.0, 0.0, 0.0]
    m.terminate()
    m.freeInstance()
