"""The compiled rigid-body controller (fmus/compiled/rigidbody_controller.fmu, generated from
RigidBodyControllerCore by fltrack.build.compiled; docs/compiled.md) against the Python core it
was generated from: steps and direct-feedthrough outputs, the anti-windup hold, ME
derivatives, directional derivatives, the parameter checks, the FMU state.

The bound.  The law is +, -, *, / in the core's order, pow for the pole's powers (OPS.pow,
C's pow as Python's float power), sqrt in the projection of a nearly orthonormal R_d; the
anti-windup rule is comparisons.  The step is the core's substep over the whole of h (no
max_substep: n = 1).  So the derived bound is 0; asserted: 1e-12 relative (the quadrotor
controller's bound; measured: 0 in every case below).  The one place the C can differ is the
sign of a zero the hold's select passes (CasADi's if_else adds both masked branches): a
state -0.0, which only yI0 = -0.0 could start, as +0.0; no case below has one."""
import math
import random
import zlib

import pytest

from fltrack.geometry import exp_so3
from fltrack.rigidbody_controller.core import RigidBodyControllerCore
from fltrack.rigidbody_controller.interface import INTERFACE
from fltrack.testing import FmuRunner, assert_needs_only_libc_and_libm
from fltrack.testing.compiled_block import (ERROR, OK, bad_parameters_message, compiled_fmu_fixture,
                                            exact_entries_and_free, jacobian_at_a_random_point,
                                            model_exchange_at_random_points, rebuilt_bytes,
                                            rel_diff, state_round_trip, validation_problems)

REL_TOL = 1e-12
NAME = "rigidbody_controller"


fmu = compiled_fmu_fixture(NAME)


def random_rd(rng, scale=1.0):
    return {f"Rd[{i},{j}]": v for (i, j), v in zip(
        [(i, j) for i in (1, 2, 3) for j in (1, 2, 3)],
        exp_so3(tuple(scale * rng.uniform(-1, 1) for _ in range(3))))}


def random_params(rng, **extra):
    p = INTERFACE.start_values()
    p.update({"M0": rng.uniform(0.5, 3), "buoyancy0": rng.uniform(0, 30),
              "pole": rng.uniform(0.5, 4), "k_R": rng.uniform(1, 6), "k_Omega": rng.uniform(1, 6),
              **random_rd(rng)})
    for k in (1, 2, 3):
        p[f"drag0_body[{k}]"] = rng.uniform(0, 2)
        p[f"yI0[{k}]"] = rng.uniform(-0.3, 0.3)
    p.update(extra)
    return p


def random_inputs(rng):
    R = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
    return ([rng.uniform(-3, 3) for _ in range(3)] + list(R)
            + [rng.uniform(-2, 2) for _ in range(6)] + [rng.uniform(-3, 3) for _ in range(9)])


#: anti-windup with nominal force limits the random commands reach (|F| up to ~100 N)
ANTI_WINDUP = {"anti_windup": 1, "force_max[1]": 8.0, "force_max[2]": 15.0, "force_max[3]": 25.0}
#: R_d = I off SO(3) by 3e-7: projected (geometry.orthonormalize, traced through branch)
NEARLY = {**{f"Rd[{i},{j}]": float(i == j) for i in (1, 2, 3) for j in (1, 2, 3)}, "Rd[1,2]": 3e-7}
CASES = [("random", 0.01, {}), ("random, h = 50 ms", 0.05, {}), ("random, h = 13.7 ms", 0.0137, {}),
         ("R_d projected", 0.01, NEARLY), ("anti-windup", 0.01, ANTI_WINDUP),
         ("anti-windup, h = 50 ms", 0.05, ANTI_WINDUP)]


@pytest.mark.parametrize("what, h, extra", CASES, ids=[c[0] for c in CASES])
def test_steps_and_feedthrough_outputs_agree_with_the_core(fmu, what, h, extra):
    """Outputs read after a set (direct feedthrough: force, torque, y follow the inputs
    before any step), then 6 doSteps with new inputs each time, against the core from the
    same state and inputs: 1e-12 relative (derived bound 0).  With anti-windup some steps
    really hold the integral (else the case would not test the rule), without it none."""
    rng = random.Random(zlib.crc32(what.encode()))
    worst, held, free = 0.0, 0, 0
    for trial in range(4):
        p = random_params(rng, **extra)
        core = RigidBodyControllerCore(p)
        if extra is NEARLY:
            assert core.Rd[1] != 3e-7 and core.Rd[0] != 1.0   # projected
        x = core.initial_state()
        r = FmuRunner(fmu, f"step{trial}")
        assert r.init(**p) == [OK] * (3 + len(p))
        u0 = [INTERFACE.var(n).start for n in INTERFACE.inputs]
        assert r.get(*INTERFACE.outputs) == core.outputs(0.0, x, u0)
        t = 0.0
        for _ in range(6):
            u = random_inputs(rng)
            assert r.set_many(dict(zip(INTERFACE.inputs, u))) == [OK] * len(u)
            worst = max(worst, rel_diff(r.get(*INTERFACE.outputs), core.outputs(t, x, u)))
            hold = core.holding(x, u)
            held, free = held + (hold is True), free + (hold is not True)
            assert r.step(h) == OK
            x = core.step(t, h, x, u)
            t += h
            worst = max(worst, rel_diff(r.get(*INTERFACE.outputs), core.outputs(t, x, u)))
        r.free()
    print(f"{what}: max relative difference {worst:.3g}; steps held {held}, integrating {free}")
    assert worst <= REL_TOL
    if extra is ANTI_WINDUP:
        assert held > 0   # measured: 15 of 24 steps held at h = 10 ms, 24 of 24 at 50 ms
    else:
        assert held == 0


@pytest.mark.parametrize("extra", [{}, ANTI_WINDUP], ids=["plain", "anti-windup"])
def test_model_exchange_derivatives_and_outputs_agree_with_the_core(fmu, extra):
    """ME derivatives (0 where the rule holds) and outputs at 20 random points: 1e-12."""
    worst, _, held = model_exchange_at_random_points(
        fmu, RigidBodyControllerCore, random_params, random_inputs, extra,
        tally=lambda core, t, xs, u: core.holding(xs, u) is True)
    print(f"ME: max relative difference {worst:.3g}, {held} of 20 points held")
    assert worst <= REL_TOL
    assert (held > 0) == bool(extra)


def test_directional_derivatives_agree_with_finite_differences_of_the_core(fmu):
    """fmi2GetDirectionalDerivative of the derivatives and outputs with respect to the
    states and inputs against central differences of the core (step 1e-6: truncation
    ~1e-12 x third derivative, rounding ~1e-10 x |entry|; bound 1e-6 relative to
    max(1, |entry|), the quadrotor controller's), and exact entries: d tau_1 / d Omega_1 =
    -k_Omega, d der(yI[2]) / d o_world[2] = 1."""
    worst, m, vr, p = jacobian_at_a_random_point(fmu, RigidBodyControllerCore, random_params,
                                                 random_inputs, relative=True)
    print(f"directional derivatives vs central differences: max relative difference {worst:.3g}")
    assert worst <= 1e-6
    assert exact_entries_and_free(m, vr, [("torque_body[1]", "Omega_body[1]"),
                                          ("der(x.yI[2])", "o_world[2]")]) == [[-p["k_Omega"]], [1.0]]


def test_the_binary_needs_only_libc_and_libm(fmu, tmp_path):
    assert_needs_only_libc_and_libm(
        fmu, "binaries/linux64/fltrack_rigidbody_controller_compiled.so", tmp_path)


def test_validate_fmu_is_clean(fmu):
    assert validation_problems(fmu) == []


BAD = [{"M0": -1.0}, {"M0": 0.0}, {"M0": -1.5e-7}, {"g": math.nan}, {"buoyancy0": -1.0},
       {"drag0_body[3]": -0.25}, {"pole": 0.0}, {"pole": -2.5}, {"k_R": -0.0},
       {"k_Omega": -1.0}, {"Rd[1,1]": 0.5}, {"Rd[3,3]": -1.0}, {"yI0[2]": -math.inf},
       {"anti_windup": 2}, {"anti_windup": -1}, {"force_max[2]": 0.0},
       {"anti_windup": 1, "force_max[1]": -3.0}, {"k_R": math.inf, "pole": -1.0}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(fmu, bad):
    want, got, exit_status, step = bad_parameters_message(fmu, RigidBodyControllerCore, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)  # fmi2ExitInitializationMode, doStep


def test_fmu_state_round_trip_is_bit_identical(fmu):
    after, replayed = state_round_trip(fmu, INTERFACE, random_params, random_inputs, ANTI_WINDUP)
    assert replayed == after


def test_the_build_is_reproducible(fmu, tmp_path):
    """A second build gives the same bytes (generated sources, gcc output, zip)."""
    assert rebuilt_bytes(NAME, tmp_path) == fmu.read_bytes()
