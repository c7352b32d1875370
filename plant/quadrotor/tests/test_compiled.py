"""The compiled plant (fmus/compiled/plant.fmu, generated from PlantCore by
fltrack.build.compiled; docs/compiled.md) against the Python core it was generated from."""
import math
import random
import zlib

import pytest

from fltrack.geometry import exp_so3
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE
from fltrack.testing import FmuRunner, assert_needs_only_libc_and_libm
from fltrack.testing.compiled_block import (ERROR, OK, bad_parameters_message, diverging_state,
                                            exact_entries_and_free, jacobian_at_a_random_point,
                                            model_exchange_at_random_points, nearly_orthonormal_r0,
                                            non_finite_inputs, rebuilt_bytes, rel_diff,
                                            state_round_trip, validation_problems)

#: the agreement the brief asks for; measured: 0 (bit-identical) on every case below
REL_TOL = 1e-12


def random_params(rng, omega_scale=1.0, **extra):
    """Parameters with a random initial state (R0 a random rotation) and inertia."""
    p = INTERFACE.start_values()
    R0 = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
    p.update({f"R0[{i},{j}]": R0[3 * (i - 1) + (j - 1)] for i in (1, 2, 3) for j in (1, 2, 3)})
    for k in (1, 2, 3):
        p[f"o0_world[{k}]"] = rng.uniform(-3, 3)
        p[f"V0_body[{k}]"] = rng.uniform(-2, 2)
        p[f"Omega0_body[{k}]"] = omega_scale * rng.uniform(-3, 3)
    p.update({"M": rng.uniform(0.5, 3), "g": 9.81, "I[1,1]": 1.3, "I[2,2]": 1.1, "I[3,3]": 2.2,
              "I[1,2]": 0.1, "I[1,3]": -0.05, "I[2,3]": 0.02, "max_substep": 0.01})
    p.update(extra)
    return p


def random_inputs(rng):
    return [rng.uniform(5, 20)] + [rng.uniform(-1, 1) for _ in range(9)]


#: actuator limits that clip most random commands (thrust 5..20 N, torques +-1 N m)
LIMITED = {"limits": True, "thrust_min": 7.0, "thrust_max": 12.0, "torque_max[1]": 0.3,
           "torque_max[2]": 0.6, "torque_max[3]": 2.0}
CASES = [("random", 1.0, 0.01, {}), ("random, 5 substeps", 1.0, 0.05, {}),
         ("random, h/max_substep not whole", 1.0, 0.0137, {}),
         ("Omega = 0 (exp_so3 at 0)", 0.0, 0.01, {}),
         ("small angles (series branch)", 1e-4, 0.01, {}),
         ("actuator limits", 1.0, 0.01, LIMITED), ("actuator limits, 5 substeps", 1.0, 0.05, LIMITED)]


@pytest.mark.parametrize("what, omega_scale, h, extra", CASES, ids=[c[0] for c in CASES])
def test_one_step_agrees_with_the_core(compiled_plant_fmu, what, omega_scale, h, extra):
    """One doStep of the compiled FMU (fmpy) and PlantCore.step from the same state and
    inputs: all outputs agree to 1e-12 relative (measured: bit-identical); with limits the
    applied commands too."""
    rng = random.Random(zlib.crc32(what.encode()))
    worst = 0.0
    u0 = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    for trial in range(5):
        p = {**random_params(rng, omega_scale), **extra}
        u = random_inputs(rng)
        core = PlantCore(p)
        x0 = core.initial_state()
        r = FmuRunner(compiled_plant_fmu, f"step{trial}")
        assert r.init(**p) == [OK] * (3 + len(p))
        assert r.get(*INTERFACE.outputs) == core.outputs(0.0, x0, u0)
        assert r.set_many(dict(zip(INTERFACE.inputs, u))) == [OK] * len(u)
        assert r.get(*INTERFACE.outputs) == core.outputs(0.0, x0, u)   # the applied commands
        assert r.step(h) == OK
        y = r.get(*INTERFACE.outputs)
        x1 = core.step(0.0, h, x0, u)
        want = core.outputs(h, x1, u)
        worst = max(worst, rel_diff(y, want))
        r.free()
    print(f"{what}: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_model_exchange_derivatives_and_outputs_agree_with_the_core(compiled_plant_fmu):
    """fmi2GetDerivatives, the der(x.*) variables (equal) and the outputs at 20 random points
    against PlantCore: 1e-12 relative (REL_TOL)."""
    worst, _ = model_exchange_at_random_points(compiled_plant_fmu, PlantCore, random_params,
                                               random_inputs, {})
    print(f"ME: max relative difference {worst:.3g}")
    assert worst <= REL_TOL


def test_the_binary_needs_only_libc_and_libm(compiled_plant_fmu, tmp_path):
    assert_needs_only_libc_and_libm(compiled_plant_fmu, "binaries/linux64/fltrack_plant_compiled.so", tmp_path)


def test_validate_fmu_is_clean(compiled_plant_fmu):
    assert validation_problems(compiled_plant_fmu) == []


BAD = [{"M": -1.0}, {"M": 0.0}, {"M": -0.0}, {"M": -1.5e-7}, {"M": math.nan}, {"g": math.inf},
       {"I[1,2]": 5.0}, {"I[1,1]": -1.0}, {"R0[1,1]": 0.5}, {"R0[3,3]": -1.0},
       {"R0[1,1]": -1.0, "R0[2,2]": -1.0, "R0[3,3]": -1.0}, {"max_substep": 0.0},
       {"max_substep": -123456.789}, {"Omega0_body[2]": -math.inf},
       {"thrust_max": 0.0}, {"thrust_min": 3.0, "thrust_max": 2.5}, {"torque_max[2]": -1.0},
       {"limits": True, "torque_max[3]": 0.0}]


@pytest.mark.parametrize("bad", BAD, ids=[str(b) for b in BAD])
def test_bad_parameters_give_the_cores_message_with_fmi2error(compiled_plant_fmu, bad):
    want, got, exit_status, step = bad_parameters_message(compiled_plant_fmu, PlantCore, bad)
    assert (got, exit_status, step) == (want, ERROR, ERROR)  # fmi2ExitInitializationMode, doStep


def test_a_nearly_orthonormal_r0_is_projected_as_the_core_does(compiled_plant_fmu):
    want, got = nearly_orthonormal_r0(compiled_plant_fmu, PlantCore)
    assert got == want


def test_non_finite_inputs_are_refused(compiled_plant_fmu):
    st, msgs, back, step = non_finite_inputs(compiled_plant_fmu, {"thrust": math.nan,
                                                                  "torque_body[2]": -math.inf})
    assert st == [ERROR, ERROR] and step == OK
    assert msgs == ["fltrack_plant: input 'thrust' = nan is not finite (at t = 0.01 s)",
                    "fltrack_plant: input 'torque_body[2]' = -inf is not finite (at t = 0.01 s)"]
    assert back == [1.0, 0.0]  # not stored ("thrust", "torque_body[2]")


def test_setting_an_output_or_a_fixed_parameter(compiled_plant_fmu):
    r = FmuRunner(compiled_plant_fmu, "bad_set")
    r.init()
    assert r.set_many({"M": 3.0, "o_world[1]": 1.0}) == [ERROR, ERROR]
    assert [m for _, m in r.messages("error")] == [
        "fltrack_plant: fmi2SetReal: parameter 'M' is fixed and cannot be changed after "
        "initialization", "fltrack_plant: fmi2SetReal: 'o_world[1]' is an output and cannot be set"]
    r.free()


def test_fmu_state_round_trip_is_bit_identical(compiled_plant_fmu):
    """Replay from a saved and serialized FMU state is bit-identical (and a truncated
    serialized state is refused)."""
    after, replayed = state_round_trip(compiled_plant_fmu, INTERFACE, random_params, random_inputs)
    assert replayed == after


def test_a_diverging_state_is_the_cores_model_error(compiled_plant_fmu):
    init, st, msgs, after = diverging_state(compiled_plant_fmu,
                                            {"thrust": 1e308, "torque_body[1]": 1e308})
    assert init == [OK] * 3 and st == ERROR and after == ERROR
    assert msgs and msgs[0].startswith(
        "fltrack_plant: the vehicle state became non-finite in the step from t = "), msgs


def test_directional_derivatives_agree_with_finite_differences_of_the_core(compiled_plant_fmu):
    """fmi2GetDirectionalDerivative (ME) of the derivatives and outputs with respect to the
    states and inputs against central differences of PlantCore.derivatives/outputs (step
    1e-6: truncation ~1e-12 x third derivative, rounding ~1e-10; bound 1e-7), and one
    entry exactly: d(dV3/dt)/d thrust = 1/M."""
    worst, m, vr, p = jacobian_at_a_random_point(compiled_plant_fmu, PlantCore, random_params,
                                                 random_inputs, relative=False)
    print(f"directional derivatives vs central differences: max difference {worst:.3g}")
    assert worst <= 1e-7
    assert exact_entries_and_free(m, vr, [("der(x.V_body[3])", "thrust")]) == [[1.0 / p["M"]]]


def test_the_build_is_reproducible(compiled_plant_fmu, tmp_path):
    """A second build gives the same bytes (generated sources, gcc output, zip)."""
    assert rebuilt_bytes("plant", tmp_path) == compiled_plant_fmu.read_bytes()


def test_the_build_says_what_is_missing(monkeypatch, tmp_path):
    """Without CasADi or gcc the build raises CBuildError naming it ('fltrack build' prints
    it as 'skipped ...' and goes on)."""
    import sys

    from fltrack.build.c_plant import CBuildError
    from fltrack.build.compiled import build_compiled
    with pytest.raises(CBuildError, match="C compiler 'no-such-cc' not found"):
        build_compiled("plant", tmp_path, cc="no-such-cc")
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi -> ImportError
    with pytest.raises(CBuildError, match="generated with CasADi, which is not installed"):
        build_compiled("plant", tmp_path)
    assert not list(tmp_path.iterdir())
