"""The compiled unicycle controller (fmus/compiled/unicycle_controller.fmu, generated from
UnicycleControllerCore by fltrack.build.compiled; docs/compiled.md) against the Python core:
steps, direct-feedthrough outputs, ME derivatives, the parameter checks, the run-time check
of the law (the forward-speed floor v_min, geometry.guard).

Bound: bit-identical (0 differing values).  Why: the traced law and RK4 substep are the
core's +, -, *, / in the core's order, the repeated pole's powers C's pow as Python's float
power (geometry.OPS.pow), the anti-windup rule's branches selects of values the float path
computes the same way, and the C layer makes the core's substeps (t + k dt, dt = h/n)."""
import math
import random

import pytest

from fltrack.contract import ModelError
from fltrack.unicycle_controller.core import UnicycleControllerCore
from fltrack.unicycle_controller.interface import INTERFACE
from fltrack.testing import assert_needs_only_libc_and_libm, model_exchange_instance
from fltrack.testing.compiled_block import (ERROR, bad_parameters_message, compiled_fmu_fixture,
                                            exact_entries_and_free, jacobian_at_a_random_point,
                                            law_failure_in_both, model_exchange_at_random_points,
                                            rebuilt_bytes, state_round_trip, steps_in_random_trials,
                                            validation_problems)

BLOCK = "unicycle_controller"
CORE = UnicycleControllerCore


fmu = compiled_fmu_fixture(BLOCK)


def random_params(rng, **extra):
    p = INTERFACE.start_values()
    p.update({"M0": rng.uniform(0.5, 3), "J0": rng.uniform(0.01, 0.5), "pole": rng.uniform(1, 4),
              "F0": rng.uniform(-1, 1), "yI0[1]": rng.uniform(-0.1, 0.1),
              "yI0[2]": rng.uniform(-0.1, 0.1), "v_min": 0.05, "max_substep": 0.01})
    p.update(extra)
    return p


def random_inputs(rng, speed=None):
    """o, R(theta), v_world = v (cos, sin) theta with |v| in [0.3, 2] (or `speed`), Omega,
    the targets."""
    th = rng.uniform(-3, 3)
    c, s = math.cos(th), math.sin(th)
    v = speed if speed is not None else rng.choice((-1, 1)) * rng.uniform(0.3, 2)
    return ([rng.uniform(-1, 1) for _ in range(2)] + [c, -s, s, c] + [v * c, v * s]
            + [rng.uniform(-1, 1)] + [rng.uniform(-1, 1) for _ in range(8)])


#: anti-windup with nominal limits that the random states and inputs reach
ANTI_WINDUP = {"anti_windup": 1, "F0": 0.2, "force_min": -0.5, "force_max": 0.5,
               "torque_max": 0.3}
CASES = [("random", 0.01, {}), ("random, 5 substeps", 0.05, {}),
         ("random, h/max_substep not whole", 0.0137, {}),
         ("anti-windup", 0.01, ANTI_WINDUP), ("anti-windup, 5 substeps", 0.05, ANTI_WINDUP)]


@pytest.mark.parametrize("what, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_and_feedthrough_outputs_are_the_cores_bit_for_bit(fmu, what, h, extra):
    """Outputs after each set (the force rate, torque and y follow the inputs), then 5
    doSteps with new inputs each, 4 random parameter sets: every value equals the core's."""
    trials = steps_in_random_trials(fmu, CORE, random_params, random_inputs, what, h, extra)
    assert trials == [(0.0, 0, [])] * 4, trials


@pytest.mark.parametrize("extra", [{}, ANTI_WINDUP], ids=["plain", "anti-windup"])
def test_model_exchange_derivatives_and_outputs_are_the_cores(fmu, extra):
    assert model_exchange_at_random_points(fmu, CORE, random_params, random_inputs,
                                           extra) == (0.0, 0)


def test_the_binary_needs_only_libc_and_libm(fmu, tmp_path):
    assert_needs_only_libc_and_libm(
        fmu, "binaries/linux64/fltrack_unicycle_controller_compiled.so", tmp_path)


def test_validate_fmu_is_clean(fmu):
    assert validation_problems(fmu) == []


BAD = [{"M0": -1.0}, {"M0": -1.5e-7}, {"J0": 0.0}, {"pole": 0.0}, {"pole": -2.5},
       {"v_min": 0.0}, {"v_min": -1.0}, {"max_substep": -123456.789}, {"F0": math.nan},
       {"yI0[2]": -math.inf}, {"anti_windup": 3}, {"anti_windup": -1},
       {"force_max": -3.0}, {"force_min": 1.0, "force_max": 0.5}, {"torque_max": -2.0}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(fmu, bad):
    want, got, exit_status, step = bad_parameters_message(fmu, CORE, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)


@pytest.mark.parametrize("speed", [0.01, -0.049, 0.0], ids=["0.01", "-0.049", "0"])
@pytest.mark.parametrize("extra", [{}, {"anti_windup": 1}], ids=["plain", "anti-windup"])
def test_the_speed_floor_is_the_cores_model_error(fmus, fmu, speed, extra):
    """A measured forward speed |v| < v_min (geometry.guard, checked in C after the traced
    substep): the core's message (SPEED_BELOW) at fmi2Error, fmi2Discard and terminated,
    then 'cannot step' -- the same messages and statuses as the Python FMU."""
    u = random_inputs(random.Random(5), speed=speed)
    seen = law_failure_in_both({"compiled": fmu, "python": fmus[BLOCK]}, CORE, extra, 0.01, u)
    assert seen["compiled"] == seen["python"]
    assert "fell below v_min = 0.05 m/s at t = 0 s" in seen["compiled"][0][1]


def test_the_speed_floor_in_the_outputs_and_derivatives_me(fmu, capfd):
    """ME with a forward speed below v_min: the outputs and the derivatives fail (fmi2Error)
    with the core's message."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2Real
    p = INTERFACE.start_values()
    md, m, vr = model_exchange_instance(fmu, "floor", p)
    core = CORE(p)
    xs = [0.1, 0.0, 0.0]
    u = random_inputs(random.Random(9), speed=0.02)
    want = []
    for fn in (core.derivatives, core.outputs):
        with pytest.raises(ModelError) as exc:
            fn(1.5, xs, u)
        want.append(f"{INTERFACE.model_name}: {exc.value}")
    assert want[0] == want[1]
    assert want[0].startswith("fltrack_unicycle_controller: forward speed |v| = 0.02 m/s fell "
                              "below v_min = 0.05 m/s at t = 1.5 s")
    capfd.readouterr()
    m.setTime(1.5)
    m.setContinuousStates((fmi2Real * 3)(*xs), 3)
    m.setReal([vr[k] for k in INTERFACE.inputs], u)
    with pytest.raises(FMICallException):
        m.getDerivatives((fmi2Real * 3)(), 3)
    with pytest.raises(FMICallException):
        m.getReal([vr["torque"]])
    out = capfd.readouterr().out
    assert out.count(want[0]) == 2, out
    m.freeInstance()


def test_fmu_state_round_trip_is_bit_identical(fmu):
    after, replayed = state_round_trip(fmu, INTERFACE, random_params, random_inputs)
    assert replayed == after


def test_directional_derivatives_agree_with_finite_differences_of_the_core(fmu):
    """d(dx, y)/d(x, u) against central differences of the core (step 1e-6, bound 1e-6
    relative to max(1, |entry|), as the quadrotor controller's), and d yI'/d o_world = 1
    exactly (d int(y)/dt = y = o - p)."""
    worst, m, vr, _ = jacobian_at_a_random_point(fmu, CORE, random_params, random_inputs,
                                                 relative=True)
    print(f"directional derivatives vs central differences: max relative difference {worst:.3g}")
    assert worst <= 1e-6
    assert exact_entries_and_free(m, vr, [("der(x.yI[1])", "o_world[1]")]) == [[1.0]]


def test_the_build_is_reproducible(fmu, tmp_path):
    assert rebuilt_bytes(BLOCK, tmp_path) == fmu.read_bytes()
