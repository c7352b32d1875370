"""The compiled controller (fmus/compiled/controller.fmu, generated from ControllerCore by
fltrack.build.compiled; docs/compiled.md) against the Python core it was generated from:
steps, direct-feedthrough outputs, ME derivatives, the parameter checks, the run-time
checks of the law (the thrust floor f_min and the zero crossing, geometry.guard)."""
import math
import random
import zlib

import pytest

from fltrack.contract import ModelError
from fltrack.controller.core import ControllerCore
from fltrack.controller.interface import INTERFACE
from fltrack.geometry import exp_so3
from fltrack.testing import FmuRunner, assert_needs_only_libc_and_libm, model_exchange_instance
from fltrack.testing.compiled_block import (DISCARD, ERROR, OK, THRUST_GUARD_FAILURES,
                                            bad_parameters_message, core_failure,
                                            exact_entries_and_free, jacobian_at_a_random_point,
                                            law_failure_in_both, model_exchange_at_random_points,
                                            rebuilt_bytes, rel_diff, stage_overshoot_in_both,
                                            state_round_trip, validation_problems)

#: the agreement asked for; measured: 0 (bit-identical) on every case below
REL_TOL = 1e-12


def random_params(rng, **extra):
    p = INTERFACE.start_values()
    p.update({"M0": rng.uniform(0.5, 3), "g": 9.81, "I0[1,1]": 1.3, "I0[2,2]": 1.1,
              "I0[3,3]": 2.2, "I0[1,2]": 0.1, "I0[1,3]": -0.05, "I0[2,3]": 0.02,
              "pole": rng.uniform(1, 6), "k_Omega": rng.uniform(1, 5),
              "f0": rng.choice((-1, 1)) * rng.uniform(5, 20), "f0_rate": rng.uniform(-2, 2),
              "max_substep": 0.01})
    for k in (1, 2, 3):
        p[f"yI0[{k}]"] = rng.uniform(-0.1, 0.1)
    p.update(extra)
    return p


def random_inputs(rng):
    R = exp_so3(tuple(rng.uniform(-0.5, 0.5) for _ in range(3)))
    return ([rng.uniform(-1, 1) for _ in range(3)] + list(R)
            + [rng.uniform(-1, 1) for _ in range(6)] + [rng.uniform(-1, 1) for _ in range(15)])


def _coefficients(**kw):
    return {"use_coefficients": True, "a0": 32.0, "a1": 80.0, "a2": 80.0, "a3": 40.0,
            "a4": 10.0, **kw}  # (s + 2)^5


#: anti-windup with nominal limits that the random states and inputs reach
ANTI_WINDUP = {"anti_windup": 1, "f0": 9.0, "thrust_min": 6.0, "thrust_max": 10.0,
               "torque_max[1]": 0.5, "torque_max[2]": 2.0, "torque_max[3]": 1.0}
CASES = [("random", 0.01, {}), ("random, 5 substeps", 0.05, {}),
         ("random, h/max_substep not whole", 0.0137, {}),
         ("use_coefficients", 0.01, _coefficients()),
         ("anti-windup", 0.01, ANTI_WINDUP), ("anti-windup, 5 substeps", 0.05, ANTI_WINDUP)]


@pytest.mark.parametrize("what, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_and_feedthrough_outputs_agree_with_the_core(compiled_controller_fmu, what, h,
                                                           extra):
    """Outputs read after a set (direct feedthrough: the torques and y follow the inputs
    before any step), then 5 doSteps with new inputs each time, against ControllerCore
    from the same state and inputs: agreement to 1e-12 relative (measured: 0)."""
    rng = random.Random(zlib.crc32(what.encode()))
    worst = 0.0
    model_errors = []
    for trial in range(4):
        p = random_params(rng, **extra)
        core = ControllerCore(p)
        x = core.initial_state()
        r = FmuRunner(compiled_controller_fmu, f"step{trial}")
        assert r.init(**p) == [OK] * (3 + len(p))
        u0 = [INTERFACE.var(n).start for n in INTERFACE.inputs]
        assert r.get(*INTERFACE.outputs) == core.outputs(0.0, x, u0)
        t = 0.0
        for _ in range(5):
            u = random_inputs(rng)
            assert r.set_many(dict(zip(INTERFACE.inputs, u))) == [OK] * len(u)
            y = r.get(*INTERFACE.outputs)  # after the set, before the step
            worst = max(worst, rel_diff(y, core.outputs(t, x, u)))
            try:
                x = core.step(t, h, x, u)
            except ModelError as exc:  # random inputs may drive f through 0: the same error
                assert r.step(h) == DISCARD
                assert r.messages("error")[-1][1] == f"{INTERFACE.model_name}: {exc}"
                model_errors.append(str(exc))
                break
            assert r.step(h) == OK
            t += h
            worst = max(worst, rel_diff(r.get(*INTERFACE.outputs), core.outputs(t, x, u)))
        r.free()
    print(f"{what}: max relative difference {worst:.3g}; the core's model errors, "
          f"reproduced: {model_errors}")
    assert worst <= REL_TOL


@pytest.mark.parametrize("extra", [{}, ANTI_WINDUP], ids=["plain", "anti-windup"])
def test_model_exchange_derivatives_and_outputs_agree_with_the_core(compiled_controller_fmu,
                                                                    extra):
    """fmi2GetDerivatives, the der(x.*) variables (equal) and the outputs at 20 random points
    against ControllerCore: 1e-12 relative (REL_TOL)."""
    worst, _ = model_exchange_at_random_points(compiled_controller_fmu, ControllerCore,
                                               random_params, random_inputs, extra)
    print(f"ME: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_the_binary_needs_only_libc_and_libm(compiled_controller_fmu, tmp_path):
    assert_needs_only_libc_and_libm(compiled_controller_fmu, "binaries/linux64/fltrack_controller_compiled.so", tmp_path)


def test_validate_fmu_is_clean(compiled_controller_fmu):
    assert validation_problems(compiled_controller_fmu) == []


BAD = [{"M0": -1.0}, {"M0": -1.5e-7}, {"g": math.nan}, {"I0[1,2]": 5.0}, {"I0[1,1]": -1.0},
       {"pole": 0.0}, {"pole": -2.5}, {"k_Omega": -0.0}, {"f_min": 0.0}, {"f0": 1e-4},
       {"f0": -0.000999, "f0_rate": 3.0}, {"f0": 0.0}, {"max_substep": -123456.789},
       {"yI0[2]": -math.inf}, _coefficients(a0=-1.0), _coefficients(a3=1.0, a2=1000.0),
       _coefficients(a4=0.0), _coefficients(a4=-3.0, pole=-1.0), _coefficients(a1=math.nan),
       {"anti_windup": 3}, {"anti_windup": -1}, {"thrust_max": 0.0}, {"torque_max[1]": -2.0},
       {"anti_windup": 1, "thrust_min": 1e-4}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(compiled_controller_fmu, bad):
    want, got, exit_status, step = bad_parameters_message(compiled_controller_fmu, ControllerCore,
                                                          bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)  # fmi2ExitInitializationMode, doStep


def test_a_check_under_the_other_boolean_value_is_not_made(compiled_controller_fmu):
    """The pole is checked only without use_coefficients, a0..a4 only with it (Params.choose)."""
    for p in (_coefficients(pole=-1.0), {"use_coefficients": False, "a0": -1.0}):
        ControllerCore(dict(INTERFACE.start_values(), **p))
        r = FmuRunner(compiled_controller_fmu, "other")
        assert r.init(**p) == [OK] * (3 + len(p))
        assert r.step(0.01) == OK
        r.free()


FAILURES = THRUST_GUARD_FAILURES


@pytest.mark.parametrize("what, p, h", FAILURES, ids=[f[0] for f in FAILURES])
def test_the_laws_model_errors_are_the_cores(fmus, compiled_controller_fmu, what, p, h):
    """The thrust floor and the zero crossing (geometry.guard in the core, checked in C
    after each traced substep): the step the core fails at, the core's message logged at
    fmi2Error, doStep fmi2Discard and terminated; later steps too -- the same messages and
    statuses as the Python FMU (fmus/controller.fmu) gives."""
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    seen = law_failure_in_both({"compiled": compiled_controller_fmu, "python": fmus["controller"]},
                               ControllerCore, p, h, u)
    assert seen["compiled"] == seen["python"]


def test_the_floor_in_the_outputs_and_derivatives_me(compiled_controller_fmu, capfd):
    """ME at a thrust state below f_min: the outputs and the derivatives fail (fmi2Error)
    with the core's message."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2Real
    p = INTERFACE.start_values()
    md, m, vr = model_exchange_instance(compiled_controller_fmu, "floor", p)
    core = ControllerCore(p)
    n = INTERFACE.n_states
    xs = [-2e-4, 0.0, 0.0, 0.0, 0.0]
    u = [INTERFACE.var(k).start for k in INTERFACE.inputs]
    want = []
    for fn in (core.derivatives, core.outputs):
        with pytest.raises(ModelError) as exc:
            fn(1.5, xs, u)
        want.append(f"{INTERFACE.model_name}: {exc.value}")
    assert want[0] == want[1] == ("fltrack_controller: thrust |f| = 0.0002 N fell below f_min = "
                                  "0.001 N at t = 1.5 s: the feedback linearization is singular "
                                  "at f = 0")
    capfd.readouterr()
    m.setTime(1.5)
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    with pytest.raises(FMICallException):
        m.getDerivatives((fmi2Real * n)(), n)
    with pytest.raises(FMICallException):
        m.getReal([vr["torque_body[1]"]])
    out = capfd.readouterr().out
    assert out.count(want[0]) == 2, out
    # a nan thrust state: the floor's other message
    xs[0] = math.nan
    with pytest.raises(ModelError) as exc:
        core.derivatives(2.25, xs, u)
    nan_msg = f"{INTERFACE.model_name}: {exc.value}"
    assert nan_msg == "fltrack_controller: thrust state is not finite at t = 2.25 s (the loop diverged)"
    m.setTime(2.25)
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    with pytest.raises(FMICallException):
        m.getDerivatives((fmi2Real * n)(), n)
    assert nan_msg in capfd.readouterr().out
    m.freeInstance()


def test_fmu_state_round_trip_is_bit_identical(compiled_controller_fmu):
    """Replay from a saved and serialized FMU state is bit-identical (and a truncated
    serialized state is refused)."""
    after, replayed = state_round_trip(compiled_controller_fmu, INTERFACE, random_params,
                                       random_inputs)
    assert replayed == after


def test_directional_derivatives_agree_with_finite_differences_of_the_core(
        compiled_controller_fmu):
    """fmi2GetDirectionalDerivative of the derivatives and outputs with respect to the
    states and inputs against central differences of ControllerCore (step 1e-6, bound 1e-6
    relative to max(1, |entry|)), and d tau_3 / d Omega_3 = -k_Omega exactly."""
    worst, m, vr, p = jacobian_at_a_random_point(compiled_controller_fmu, ControllerCore,
                                                 random_params, random_inputs, relative=True)
    print(f"directional derivatives vs central differences: max relative difference {worst:.3g}")
    assert worst <= 1e-6
    assert exact_entries_and_free(m, vr, [("torque_body[3]", "Omega_body[3]")]) == [[-p["k_Omega"]]]


def test_the_build_is_reproducible(compiled_controller_fmu, tmp_path):
    """A second build gives the same bytes (generated sources, gcc output, zip)."""
    assert rebuilt_bytes("controller", tmp_path) == compiled_controller_fmu.read_bytes()


# ---------------------------------------------------------------------- FMI 3.0
@pytest.mark.parametrize("what, p, h", FAILURES, ids=[f[0] for f in FAILURES])
def test_the_laws_model_errors_in_fmi3_are_the_python_fmi3_fmus(fmus3, compiled3, what, p, h):
    """The thrust guards in the compiled FMI 3 FMU (fmus/compiled/fmi3/controller.fmu): the
    step the core fails at, the core's message, fmi3DoStep fmi3Error with
    terminateSimulation, then 'cannot step: ...' and fmi3Error -- message for message and
    status for status what the Python FMI 3 FMU (fmus/fmi3/controller.fmu) gives."""
    from fltrack.testing import Fmu3Runner
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    at, want = core_failure(ControllerCore, dict(INTERFACE.start_values(), **p), h, u, 200)
    seen = {}
    for kind, fmu in (("compiled", compiled3["controller"]), ("python", fmus3["controller"])):
        r = Fmu3Runner(fmu, f"law3_{kind}")
        assert r.init(p) == [OK] * (2 + len(p))
        statuses = [r.step(h) for _ in range(at + 2)]
        assert statuses == [(OK, False)] * at + [(ERROR, True)] * 2
        seen[kind] = r.errors()
        assert seen[kind] == [want, f"{INTERFACE.model_name}: cannot step: {want}"]
        r.free()
    assert seen["compiled"] == seen["python"]


def test_the_floor_in_fmi3_model_exchange(fmus3, compiled3):
    """ME at a thrust state below f_min: the compiled FMI 3 FMU's derivatives and outputs
    fail with fmi3Error and the core's message; the Python FMI 3 FMU logs the same message
    (its binary cannot return an error: NaN derivatives)."""
    from fmpy.fmi3 import fmi3Float64
    from fltrack.testing import Fmu3Runner
    xs = [-2e-4, 0.0, 0.0, 0.0, 0.0]
    core = ControllerCore(INTERFACE.start_values())
    with pytest.raises(ModelError) as exc:
        core.derivatives(1.5, xs, [INTERFACE.var(k).start for k in INTERFACE.inputs])
    want = f"{INTERFACE.model_name}: {exc.value}"
    seen = {}
    for kind, fmu in (("compiled", compiled3["controller"]), ("python", fmus3["controller"])):
        r = Fmu3Runner(fmu, f"floor3_{kind}", me=True)
        r.init()
        assert r.f["fmi3SetTime"](r.c, 1.5) == OK and r.set_states(xs) == OK
        st, dx = r.states("fmi3GetContinuousStateDerivatives")
        if kind == "compiled":
            assert st == ERROR
            assert r.get_status("fmi3GetFloat64", fmi3Float64, ["torque_body[1]"])[0] == ERROR
        else:
            assert st == OK and all(math.isnan(v) for v in dx)
        seen[kind] = r.errors()
        r.free()
    assert seen["compiled"][0] == seen["python"][0] == want
def test_a_stage_overshoot_is_halved_in_c_as_in_the_core(fmus, compiled_controller_fmu):
    """A start whose first substep overshoots f = 0 only at its RK4 stages
    (controller/quadrotor/tests/test_core.py OVERSHOOT): the core's step halves the substep and goes
    on; the C layer halves the traced substep the same way (geometry.STAGE_HALVINGS): both
    FMUs step OK and agree with the core to the bit over 5 steps, the Python FMU too."""
    stage_overshoot_in_both({"compiled": compiled_controller_fmu, "python": fmus["controller"]},
                            ControllerCore, {"f0": 1e-3, "f0_rate": -0.3, "f_min": 1e-9})
