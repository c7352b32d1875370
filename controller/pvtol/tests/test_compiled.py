"""The compiled PVTOL/hovercraft controller (fmus/compiled/pvtol_controller.fmu, generated
from PvtolControllerCore by fltrack.build.compiled; docs/compiled.md) against the Python
core: steps, direct-feedthrough outputs, ME derivatives, the parameter checks, the run-time
checks of the law (the thrust floor f_min and the zero crossing, geometry.guard, inherited
from the quadrotor controller).

Bound: bit-identical (0 differing values).  Why: the traced law and RK4 substep are the
core's +, -, *, / in the core's order, the repeated pole's powers are C's pow as Python's
float power (geometry.OPS.pow), the anti-windup rule's branches are selects of values the
float path computes the same way (fltrack/actuators.py), and the C layer makes the core's
substeps and its halvings on a stage overshoot (geometry.STAGE_HALVINGS)."""
import math

import pytest

from fltrack.pvtol_controller.core import PvtolControllerCore
from fltrack.pvtol_controller.interface import INTERFACE
from fltrack.testing import FmuRunner, assert_needs_only_libc_and_libm
from fltrack.testing.compiled_block import (ERROR, OK, THRUST_GUARD_FAILURES,
                                            bad_parameters_message, compiled_fmu_fixture,
                                            exact_entries_and_free, jacobian_at_a_random_point,
                                            law_failure_in_both, model_exchange_at_random_points,
                                            rebuilt_bytes, stage_overshoot_in_both,
                                            state_round_trip, steps_in_random_trials,
                                            validation_problems)

BLOCK = "pvtol_controller"
CORE = PvtolControllerCore


fmu = compiled_fmu_fixture(BLOCK)


def random_params(rng, **extra):
    p = INTERFACE.start_values()
    p.update({"M0": rng.uniform(0.5, 3), "J0": rng.uniform(0.01, 0.5), "g": 9.81,
              "drag0": rng.uniform(0, 0.5), "pole": rng.uniform(1, 6),
              "f0": rng.choice((-1, 1)) * rng.uniform(5, 20), "f0_rate": rng.uniform(-2, 2),
              "yI0[1]": rng.uniform(-0.1, 0.1), "yI0[2]": rng.uniform(-0.1, 0.1),
              "max_substep": 0.01})
    p.update(extra)
    return p


def random_inputs(rng):
    th = rng.uniform(-0.5, 0.5)
    c, s = math.cos(th), math.sin(th)
    return ([rng.uniform(-1, 1) for _ in range(2)] + [c, -s, s, c]
            + [rng.uniform(-1, 1) for _ in range(3)] + [rng.uniform(-1, 1) for _ in range(10)])


def _coefficients(**kw):
    return {"use_coefficients": True, "a0": 32.0, "a1": 80.0, "a2": 80.0, "a3": 40.0,
            "a4": 10.0, **kw}  # (s + 2)^5


#: anti-windup with nominal limits that the random states and inputs reach
ANTI_WINDUP = {"anti_windup": 1, "f0": 9.0, "thrust_min": 6.0, "thrust_max": 10.0,
               "torque_max": 0.5}
CASES = [("random", 0.01, {}), ("random, 5 substeps", 0.05, {}),
         ("random, h/max_substep not whole", 0.0137, {}),
         ("use_coefficients", 0.01, _coefficients()),
         ("anti-windup", 0.01, ANTI_WINDUP), ("anti-windup, 5 substeps", 0.05, ANTI_WINDUP)]


@pytest.mark.parametrize("what, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_and_feedthrough_outputs_are_the_cores_bit_for_bit(fmu, what, h, extra):
    """Outputs after each set (the torque and y follow the inputs before a step), then 5
    doSteps with new inputs each, 4 random parameter sets: every value equals the core's
    (module docstring); a step the core refuses is refused with its message."""
    trials = steps_in_random_trials(fmu, CORE, random_params, random_inputs, what, h, extra)
    print(f"{what}: the core's model errors, reproduced: {[e for _, _, e in trials]}")
    assert [(worst, differ) for worst, differ, _ in trials] == [(0.0, 0)] * 4, trials


@pytest.mark.parametrize("extra", [{}, ANTI_WINDUP], ids=["plain", "anti-windup"])
def test_model_exchange_derivatives_and_outputs_are_the_cores(fmu, extra):
    assert model_exchange_at_random_points(fmu, CORE, random_params, random_inputs,
                                           extra) == (0.0, 0)


def test_the_binary_needs_only_libc_and_libm(fmu, tmp_path):
    assert_needs_only_libc_and_libm(fmu, "binaries/linux64/fltrack_pvtol_controller_compiled.so",
                                    tmp_path)


def test_validate_fmu_is_clean(fmu):
    assert validation_problems(fmu) == []


BAD = [{"M0": -1.0}, {"M0": -1.5e-7}, {"J0": 0.0}, {"g": math.nan}, {"drag0": -0.5},
       {"pole": 0.0}, {"pole": -2.5}, {"f_min": 0.0}, {"f0": 1e-4},
       {"f0": -0.000999, "f0_rate": 3.0}, {"f0": 0.0}, {"max_substep": -123456.789},
       {"yI0[2]": -math.inf}, _coefficients(a0=-1.0), _coefficients(a3=1.0, a2=1000.0),
       _coefficients(a4=0.0), _coefficients(a4=-3.0, pole=-1.0), _coefficients(a1=math.nan),
       {"anti_windup": 3}, {"anti_windup": -1}, {"thrust_max": 0.0}, {"torque_max": -2.0},
       {"anti_windup": 1, "thrust_min": 1e-4}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(fmu, bad):
    want, got, exit_status, step = bad_parameters_message(fmu, CORE, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)


def test_a_check_under_the_other_boolean_value_is_not_made(fmu):
    """The pole is checked only without use_coefficients, a0..a4 only with it (Params.choose)."""
    for p in (_coefficients(pole=-1.0), {"use_coefficients": False, "a0": -1.0}):
        CORE(dict(INTERFACE.start_values(), **p))
        r = FmuRunner(fmu, "other")
        assert r.init(**p) == [OK] * (3 + len(p))
        assert r.step(0.01) == OK
        r.free()


FAILURES = THRUST_GUARD_FAILURES


@pytest.mark.parametrize("what, p, h", FAILURES, ids=[f[0] for f in FAILURES])
def test_the_laws_model_errors_are_the_cores(fmus, fmu, what, p, h):
    """The thrust floor and the zero crossing (geometry.guard, checked in C after each
    traced substep): at the core's step, the core's message at fmi2Error, fmi2Discard and
    terminated, then 'cannot step' -- the same messages and statuses as the Python FMU."""
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    seen = law_failure_in_both({"compiled": fmu, "python": fmus[BLOCK]}, CORE, p, h, u)
    assert seen["compiled"] == seen["python"]


def test_fmu_state_round_trip_is_bit_identical(fmu):
    after, replayed = state_round_trip(fmu, INTERFACE, random_params, random_inputs)
    assert replayed == after


def test_directional_derivatives_agree_with_finite_differences_of_the_core(fmu):
    """d(dx, y)/d(x, u) against central differences of the core (step 1e-6, bound 1e-6
    relative to max(1, |entry|), as the quadrotor controller's: the law's entries reach
    ~1e3 (a0 = pole^5) and the difference quotient's rounding is ~1e-16 x |f| / 1e-6), and
    d f'/d x.f_rate = 1 exactly (the thrust chain f' = f_rate)."""
    worst, m, vr, _ = jacobian_at_a_random_point(fmu, CORE, random_params, random_inputs,
                                                 relative=True)
    print(f"directional derivatives vs central differences: max relative difference {worst:.3g}")
    assert worst <= 1e-6
    assert exact_entries_and_free(m, vr, [("der(x.f)", "x.f_rate")]) == [[1.0]]


def test_the_build_is_reproducible(fmu, tmp_path):
    assert rebuilt_bytes(BLOCK, tmp_path) == fmu.read_bytes()


def test_a_stage_overshoot_is_halved_in_c_as_in_the_core(fmus, fmu):
    """A start whose first substep overshoots f = 0 only at its RK4 stages: the core's step
    (the quadrotor controller's, inherited) halves the substep and goes on; the C layer
    halves the traced substep the same way: both FMUs step OK and equal the core bit for
    bit over 5 steps."""
    stage_overshoot_in_both({"compiled": fmu, "python": fmus[BLOCK]}, CORE,
                            {"f0": 1e-3, "f0_rate": -0.3, "f_min": 1e-9})
