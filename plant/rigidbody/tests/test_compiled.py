"""The compiled rigid-body plant (fmus/compiled/rigidbody_plant.fmu, generated from
RigidBodyPlantCore by fltrack.build.compiled; docs/compiled.md) against the Python core it was
generated from: steps, the applied (saturated) commands, ME derivatives, directional
derivatives, the parameter checks, the FMU state.

The bound.  The generated C makes the core's IEEE-754 double operations in the core's order
(CasADi keeps the expression graph, cse only merges identical operations; sin, cos, sqrt are
libm's, as Python's math calls), and the step's substep count the same two operations as
RigidBodyCore.step: so the derived bound is 0, and 1e-12 relative is what is asserted (the
quadrotor plant's bound; measured: 0 in every case below)."""
import math
import random
import zlib

import pytest

from fltrack.geometry import exp_so3
from fltrack.rigidbody_plant.core import RigidBodyPlantCore
from fltrack.rigidbody_plant.interface import INTERFACE
from fltrack.testing import FmuRunner, assert_needs_only_libc_and_libm
from fltrack.testing.compiled_block import (ERROR, OK, bad_parameters_message, compiled_fmu_fixture,
                                            diverging_state, exact_entries_and_free,
                                            jacobian_at_a_random_point,
                                            model_exchange_at_random_points, nearly_orthonormal_r0,
                                            non_finite_inputs, rebuilt_bytes, rel_diff,
                                            state_round_trip, validation_problems)

REL_TOL = 1e-12
NAME = "rigidbody_plant"


fmu = compiled_fmu_fixture(NAME)


def random_params(rng, omega_scale=1.0, **extra):
    """A random initial state (R0 a random rotation), mass, non-diagonal inertia, buoyancy and
    drag."""
    p = INTERFACE.start_values()
    R0 = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
    p.update({f"R0[{i},{j}]": R0[3 * (i - 1) + (j - 1)] for i in (1, 2, 3) for j in (1, 2, 3)})
    for k in (1, 2, 3):
        p[f"o0_world[{k}]"] = rng.uniform(-3, 3)
        p[f"V0_body[{k}]"] = rng.uniform(-2, 2)
        p[f"Omega0_body[{k}]"] = omega_scale * rng.uniform(-3, 3)
        p[f"drag_body[{k}]"] = rng.uniform(0, 2)
    p.update({"M": rng.uniform(0.5, 3), "buoyancy": rng.uniform(0, 30), "I[1,1]": 1.3,
              "I[2,2]": 1.1, "I[3,3]": 2.2, "I[1,2]": 0.1, "I[1,3]": -0.05, "I[2,3]": 0.02,
              "max_substep": 0.01})
    return p


def random_inputs(rng):
    return ([rng.uniform(-20, 20) for _ in range(3)] + [rng.uniform(-2, 2) for _ in range(3)]
            + [rng.uniform(-1, 1) for _ in range(6)])


#: actuator limits that clip most random commands (forces +-20 N, torques +-2 N m)
LIMITED = {"limits": True, "force_max[1]": 5.0, "force_max[2]": 12.0, "force_max[3]": 30.0,
           "torque_max[1]": 0.3, "torque_max[2]": 0.6, "torque_max[3]": 3.0}
CASES = [("random", 1.0, 0.01, {}), ("random, 5 substeps", 1.0, 0.05, {}),
         ("random, h/max_substep not whole", 1.0, 0.0137, {}),
         ("Omega = 0 (exp_so3 at 0)", 0.0, 0.01, {}),
         ("small angles (series branch)", 1e-4, 0.01, {}),
         ("actuator limits", 1.0, 0.01, LIMITED), ("actuator limits, 5 substeps", 1.0, 0.05, LIMITED)]


@pytest.mark.parametrize("what, omega_scale, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_agree_with_the_core(fmu, what, omega_scale, h, extra):
    """The outputs (the applied commands among them) at initialization, after a set and after
    each of 4 doSteps with new random inputs, against RigidBodyPlantCore from the same state:
    1e-12 relative (derived bound 0, see the module's docstring); with limits, some command
    is really clipped (else the case would test nothing)."""
    rng = random.Random(zlib.crc32(what.encode()))
    worst, clipped = 0.0, 0
    u0 = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    for trial in range(4):
        p = {**random_params(rng, omega_scale), **extra}
        core = RigidBodyPlantCore(p)
        x = core.initial_state()
        r = FmuRunner(fmu, f"step{trial}")
        assert r.init(**p) == [OK] * (3 + len(p))
        assert r.get(*INTERFACE.outputs) == core.outputs(0.0, x, u0)
        t = 0.0
        for _ in range(4):
            u = random_inputs(rng)
            assert r.set_many(dict(zip(INTERFACE.inputs, u))) == [OK] * len(u)
            assert r.get(*INTERFACE.outputs) == core.outputs(t, x, u)   # the applied commands
            clipped += sum(a != c for a, c in zip(core.applied(u)[0:6], u[0:6]))
            assert r.step(h) == OK
            x = core.step(t, h, x, u)
            t += h
            worst = max(worst, rel_diff(r.get(*INTERFACE.outputs), core.outputs(t, x, u)))
        r.free()
    print(f"{what}: max relative difference {worst:.3g}, {clipped} commands clipped")
    assert worst <= REL_TOL
    assert (clipped > 0) == bool(extra)


@pytest.mark.parametrize("extra", [{}, LIMITED], ids=["limits off", "limits on"])
def test_a_negative_zero_command_is_applied_as_negative_zero(fmu, extra):
    """The saturation selects the box, not the result (CasADi's if_else would turn -0.0 into
    +0.0): a -0.0 command comes out -0.0, with and without limits, as in the core."""
    r = FmuRunner(fmu, "zero")
    assert r.init(**extra) == [OK] * (3 + len(extra))
    cmds = INTERFACE.inputs[0:6]
    assert r.set_many({n: -0.0 for n in cmds}) == [OK] * 6
    got = r.get(*[n for n in INTERFACE.outputs if "applied" in n])
    assert [math.copysign(1.0, v) for v in got] == [-1.0] * 6
    r.free()


def test_model_exchange_derivatives_and_outputs_agree_with_the_core(fmu):
    """fmi2GetDerivatives, the der(x.*) variables (equal) and the outputs at 10 random points,
    without and with limits, against the core: 1e-12 relative (REL_TOL)."""
    for extra in ({}, LIMITED):
        worst, _ = model_exchange_at_random_points(fmu, RigidBodyPlantCore, random_params,
                                                   random_inputs, extra, points=10)
        print(f"ME {extra and 'limits' or 'plain'}: max relative difference {worst:.3g}")
        assert worst <= REL_TOL


def test_directional_derivatives_agree_with_finite_differences_of_the_core(fmu):
    """fmi2GetDirectionalDerivative (ME) of the derivatives and outputs with respect to the
    states and inputs against central differences of the core (step 1e-6: truncation ~1e-12
    x third derivative, rounding ~1e-10 with values of order 10; bound 1e-7, the quadrotor
    plant's), and two entries exactly: d(dV1/dt)/d force_body[1] = 1/M,
    d(dV2/dt)/d V_body[2] = -drag_body[2]/M."""
    worst, m, vr, p = jacobian_at_a_random_point(fmu, RigidBodyPlantCore, random_params,
                                                 random_inputs, relative=False)
    print(f"directional derivatives vs central differences: max difference {worst:.3g}")
    assert worst <= 1e-7
    assert exact_entries_and_free(m, vr, [("der(x.V_body[1])", "force_body[1]"),
                                          ("der(x.V_body[2])", "x.V_body[2]")]) == [[1.0 / p["M"]], [-(p["drag_body[2]"] / p["M"])]]


def test_the_binary_needs_only_libc_and_libm(fmu, tmp_path):
    assert_needs_only_libc_and_libm(fmu, "binaries/linux64/fltrack_rigidbody_plant_compiled.so",
                                    tmp_path)


def test_validate_fmu_is_clean(fmu):
    assert validation_problems(fmu) == []


BAD = [{"M": -1.0}, {"M": 0.0}, {"M": -1.5e-7}, {"M": math.nan}, {"g": math.inf},
       {"I[1,2]": 5.0}, {"I[1,1]": -1.0}, {"buoyancy": -0.0001}, {"buoyancy": math.nan},
       {"drag_body[2]": -0.5}, {"drag_body[1]": -1e-300, "drag_body[3]": -2.0},
       {"R0[1,1]": 0.5}, {"R0[3,3]": -1.0}, {"max_substep": 0.0}, {"Omega0_body[2]": -math.inf},
       {"force_max[3]": 0.0}, {"torque_max[1]": -1.0}, {"limits": True, "force_max[1]": -0.0}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(fmu, bad):
    want, got, exit_status, step = bad_parameters_message(fmu, RigidBodyPlantCore, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)  # fmi2ExitInitializationMode, doStep


def test_a_nearly_orthonormal_r0_is_projected_as_the_core_does(fmu):
    want, got = nearly_orthonormal_r0(fmu, RigidBodyPlantCore)
    assert got == want


def test_non_finite_inputs_are_refused(fmu):
    st, msgs, back, step = non_finite_inputs(fmu, {"force_body[3]": math.nan,
                                                   "torque_body[2]": -math.inf})
    assert st == [ERROR, ERROR] and step == OK
    assert msgs == [
        "fltrack_rigidbody_plant: input 'force_body[3]' = nan is not finite (at t = 0.01 s)",
        "fltrack_rigidbody_plant: input 'torque_body[2]' = -inf is not finite (at t = 0.01 s)"]
    assert back == [0.0, 0.0]  # not stored ("force_body[3]", "torque_body[2]")


def test_fmu_state_round_trip_is_bit_identical(fmu):
    after, replayed = state_round_trip(fmu, INTERFACE, random_params, random_inputs, LIMITED)
    assert replayed == after


def test_a_diverging_state_is_the_cores_model_error(fmu):
    init, st, msgs, after = diverging_state(fmu, {"force_body[1]": 1e308, "torque_body[1]": 1e308})
    assert init == [OK] * 3 and st == ERROR and after == ERROR
    assert msgs and msgs[0].startswith(
        "fltrack_rigidbody_plant: the vehicle state became non-finite in the step from t = "), msgs


def test_the_build_is_reproducible(fmu, tmp_path):
    """A second build gives the same bytes (generated sources, gcc output, zip)."""
    assert rebuilt_bytes(NAME, tmp_path) == fmu.read_bytes()
