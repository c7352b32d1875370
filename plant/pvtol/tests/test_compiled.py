"""The compiled PVTOL/hovercraft plant (fmus/compiled/pvtol_plant.fmu, generated from
PvtolPlantCore by fltrack.build.compiled; docs/compiled.md) against the Python core.

Bound: bit-identical (0 differing values).  Why: the traced RK4 substep and the rates are
the core's IEEE operations (+, -, *, /) in the core's order, CasADi's generated C calls the
same libm cos and sin that Python's math module calls (glibc), and the C layer makes the
core's substep count and size (n = max(1, ceil(h/max_substep - 1e-9)), dt = h/n); the
saturation is fmax as Python's max for finite commands (fltrack/actuators.py)."""
import math

import pytest

from fltrack.pvtol_plant.core import PvtolPlantCore
from fltrack.pvtol_plant.interface import INTERFACE
from fltrack.testing import assert_needs_only_libc_and_libm
from fltrack.testing.compiled_block import (ERROR, OK, bad_parameters_message, compiled_fmu_fixture,
                                            diverging_state, exact_entries_and_free,
                                            jacobian_at_a_random_point,
                                            model_exchange_at_random_points, rebuilt_bytes,
                                            state_round_trip, steps_in_random_trials,
                                            validation_problems)

BLOCK = "pvtol_plant"


fmu = compiled_fmu_fixture(BLOCK)


def random_params(rng, **extra):
    p = INTERFACE.start_values()
    p.update({"M": rng.uniform(0.5, 3), "J": rng.uniform(0.01, 0.5), "g": 9.81,
              "drag_body[1]": rng.uniform(0, 0.5), "drag_body[2]": rng.uniform(0, 0.5),
              "o0_world[1]": rng.uniform(-3, 3), "o0_world[2]": rng.uniform(-3, 3),
              "theta0": rng.uniform(-3, 3), "v0_world[1]": rng.uniform(-2, 2),
              "v0_world[2]": rng.uniform(-2, 2), "omega0": rng.uniform(-3, 3),
              "max_substep": 0.01})
    p.update(extra)
    return p


def random_inputs(rng):
    return [rng.uniform(0, 30), rng.uniform(-1, 1)] + [rng.uniform(-1, 1) for _ in range(3)]


#: actuator limits that clip most random commands (thrust 0..30 N, torque +-1 N m)
LIMITED = {"limits": True, "thrust_min": 5.0, "thrust_max": 20.0, "torque_max": 0.4}
CASES = [("random", 0.01, {}), ("random, 5 substeps", 0.05, {}),
         ("random, h/max_substep not whole", 0.0137, {}),
         ("actuator limits", 0.01, LIMITED), ("actuator limits, 5 substeps", 0.05, LIMITED)]


@pytest.mark.parametrize("what, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_are_the_cores_bit_for_bit(fmu, what, h, extra):
    """5 doSteps with new inputs each time (and the outputs after each set: the applied
    commands are direct feedthrough), 4 random parameter sets: every value equals the
    core's (module docstring: why the bound is 0)."""
    trials = steps_in_random_trials(fmu, PvtolPlantCore, random_params, random_inputs, what, h,
                                    extra)
    assert trials == [(0.0, 0, [])] * 4, trials


@pytest.mark.parametrize("extra", [{}, LIMITED], ids=["plain", "limits"])
def test_model_exchange_derivatives_and_outputs_are_the_cores(fmu, extra):
    assert model_exchange_at_random_points(fmu, PvtolPlantCore, random_params, random_inputs,
                                           extra) == (0.0, 0)


def test_the_binary_needs_only_libc_and_libm(fmu, tmp_path):
    assert_needs_only_libc_and_libm(fmu, "binaries/linux64/fltrack_pvtol_plant_compiled.so", tmp_path)


def test_validate_fmu_is_clean(fmu):
    assert validation_problems(fmu) == []


BAD = [{"M": -1.0}, {"M": 0.0}, {"M": -1.5e-7}, {"J": -0.0}, {"g": math.nan},
       {"drag_body[1]": -0.1}, {"drag_body[2]": -1e-9}, {"max_substep": 0.0},
       {"omega0": -math.inf}, {"thrust_max": 0.0}, {"thrust_min": 3.0, "thrust_max": 2.5},
       {"torque_max": -1.0}, {"limits": True, "torque_max": 0.0}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(fmu, bad):
    want, got, exit_status, step = bad_parameters_message(fmu, PvtolPlantCore, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)


def test_fmu_state_round_trip_is_bit_identical(fmu):
    after, replayed = state_round_trip(fmu, INTERFACE, random_params, random_inputs)
    assert replayed == after


def test_a_diverging_state_is_the_cores_model_error(fmu):
    """A state that overflows: the core's message (checked_rk4's, PvtolPlantCore.NONFINITE_TEXT),
    fmi2Error, and every later step too."""
    init, st, msgs, after = diverging_state(fmu, {"thrust": 1e308, "torque": 1e308})
    assert init == [OK] * 3 and st == ERROR and after == ERROR
    assert msgs and msgs[0].startswith(
        "fltrack_pvtol_plant: the vehicle state became non-finite in the step from t = "), msgs


def test_directional_derivatives_agree_with_finite_differences_of_the_core(fmu):
    """d(dx, y)/d(x, u) against central differences of the core (step 1e-6: truncation
    ~1e-12 x the third derivative, rounding ~1e-10 / 1e-6; bound 1e-7 absolute, as the
    quadrotor plant's), and d(domega/dt)/d torque = 1/J exactly."""
    worst, m, vr, p = jacobian_at_a_random_point(fmu, PvtolPlantCore, random_params,
                                                 random_inputs, relative=False)
    print(f"directional derivatives vs central differences: max difference {worst:.3g}")
    assert worst <= 1e-7
    assert exact_entries_and_free(m, vr, [("der(x.omega)", "torque")]) == [[1.0 / p["J"]]]


def test_the_build_is_reproducible(fmu, tmp_path):
    assert rebuilt_bytes(BLOCK, tmp_path) == fmu.read_bytes()
