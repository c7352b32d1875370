"""Unit tests of the plant model core (eqs. 2-5) and its RKMK4 integrator."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fltrack.contract import ModelError, ParameterError
from fltrack.geometry import exp_so3, mat_mul, mat_vec, orthonormality_error
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def inputs(f=0.0, tau=(0.0, 0.0, 0.0), dchi=(0.0, 0.0, 0.0), dT=(0.0, 0.0, 0.0)):
    return [f, *tau, *dchi, *dT]


def state(R=None, o=(0, 0, 0), V=(0, 0, 0), W=(0, 0, 0)):
    R = R if R is not None else exp_so3((0.3, -0.2, 0.5))
    return list(R) + list(map(float, o)) + list(map(float, V)) + list(map(float, W))


ASYM = {"I[1,1]": 1.0, "I[2,2]": 1.5, "I[3,3]": 2.2, "I[1,2]": 0.1, "I[1,3]": -0.05, "I[2,3]": 0.2}


def integrate_reference(core, x0, u, T):
    sol = solve_ivp(lambda t, x: core.derivatives(t, list(x), u), (0, T), x0, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    return sol.y[:, -1]


def test_derivatives_match_the_paper_equations():
    core = PlantCore(params(M=2.0, g=9.81, **ASYM))
    R = exp_so3((0.3, -0.2, 0.5))
    V, W = (1.0, -2.0, 0.5), (0.4, -0.3, 1.1)
    u = inputs(f=12.0, tau=(0.2, -0.1, 0.3), dchi=(0.5, 0.1, -0.2), dT=(0.01, 0.02, -0.03))
    d = np.array(core.derivatives(0.0, state(R, (1, 2, 3), V, W), u))
    Rm = np.array(R).reshape(3, 3)
    What = np.array([[0, -W[2], W[1]], [W[2], 0, -W[0]], [-W[1], W[0], 0]])
    I = np.array(core.I).reshape(3, 3)
    assert np.allclose(d[0:9], (Rm @ What).ravel(), atol=1e-14)                        # (2)
    assert np.allclose(d[9:12], Rm @ V, atol=1e-14)                                     # (3)
    Vd = -np.cross(W, V) + np.array([0, 0, 12.0 / 2.0]) - 9.81 * Rm.T @ [0, 0, 1] + Rm.T @ [0.5, 0.1, -0.2]
    assert np.allclose(d[12:15], Vd, atol=1e-13)                                        # (4)
    Wd = np.linalg.solve(I, np.cross(I @ W, W) + [0.2, -0.1, 0.3]) + [0.01, 0.02, -0.03]
    assert np.allclose(d[15:18], Wd, atol=1e-13)                                        # (5)


def test_rkmk4_is_fourth_order_and_matches_a_tight_reference():
    core = PlantCore(params(**ASYM, max_substep=1.0))
    u = inputs(f=1.3, tau=(0.3, -0.5, 0.2), dchi=(0.2, 0.0, 0.1), dT=(0.1, 0.0, -0.1))
    x0 = state(W=(2.0, -1.0, 3.0), V=(1.0, 0.0, -1.0))
    T = 1.0
    ref = integrate_reference(core, x0, u, T)
    errs = []
    for n in (20, 40, 80):
        x = x0
        for k in range(n):
            x = core.step(k * T / n, T / n, x, u)
        errs.append(np.abs(np.array(x) - ref).max())
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(14.0 < r < 18.0 for r in ratios), (errs, ratios)   # 2^4 = 16
    assert errs[-1] < 5e-7   # measured 2.4e-7 at h = 12.5 ms, |Omega| ~ 4 rad/s


def test_substeps_split_the_communication_step():
    core = PlantCore(params(**ASYM, max_substep=0.01))
    u = inputs(f=1.0, tau=(0.3, -0.5, 0.2))
    x0 = state(W=(2.0, -1.0, 3.0))
    one = core.step(0.0, 0.1, x0, u)             # 10 substeps
    x = x0
    for k in range(10):
        x = PlantCore(params(**ASYM, max_substep=1.0)).step(0.01 * k, 0.01, x, u)
    assert np.abs(np.array(one) - np.array(x)).max() < 1e-14


def test_torque_free_body_conserves_energy_and_world_angular_momentum():
    core = PlantCore(params(**ASYM))
    u = inputs(f=0.0)
    x = state(W=(3.0, -2.0, 1.0))
    I = np.array(core.I).reshape(3, 3)

    def invariants(x):
        R = np.array(x[0:9]).reshape(3, 3)
        W = np.array(x[15:18])
        return 0.5 * W @ I @ W, R @ I @ W

    e0, L0 = invariants(x)
    for k in range(1000):   # 10 s at h = 10 ms
        x = core.step(0.01 * k, 0.01, x, u)
    e1, L1 = invariants(x)
    assert abs(e1 - e0) / e0 < 1e-7
    assert np.abs(L1 - L0).max() / np.linalg.norm(L0) < 1e-7


def test_free_fall_and_hover_are_exact():
    g = 9.81
    core = PlantCore(params(M=2.0, g=g))
    x0 = state(R=(1, 0, 0, 0, 1, 0, 0, 0, 1), o=(1, 2, 3), V=(1, 0, 0))
    x = core.step(0.0, 0.5, x0, inputs(f=0.0, dchi=(0.2, 0.0, 0.0)))
    o = np.array(x[9:12])
    assert np.allclose(o, [1 + 0.5 + 0.5 * 0.2 * 0.25, 2, 3 - 0.5 * g * 0.25], atol=1e-12)
    x = core.step(0.0, 0.5, x0, inputs(f=2.0 * g))
    assert np.allclose(x[9:12], [1.5, 2, 3], atol=1e-12)


def test_outputs_in_interface_order():
    core = PlantCore(params())
    R = exp_so3((0.1, 0.2, -0.3))
    x = state(R, o=(1, 2, 3), V=(4, 5, 6), W=(7, 8, 9))
    y = core.outputs(0.0, x, inputs(f=7.5, tau=(-3.0, 0.5, 9.0)))
    names = INTERFACE.outputs
    assert len(y) == len(names)
    get = dict(zip(names, y))
    assert [get[f"o_world[{i}]"] for i in (1, 2, 3)] == [1, 2, 3]
    assert np.allclose([get[f"v_world[{i}]"] for i in (1, 2, 3)], mat_vec(R, (4, 5, 6)))
    assert [get[f"Omega_body[{i}]"] for i in (1, 2, 3)] == [7, 8, 9]
    assert get["R[2,3]"] == R[5]
    assert get["orthonormality_error"] < 1e-15
    # limits off (the default): the applied commands are the commands
    assert get["thrust_applied"] == 7.5
    assert [get[f"torque_applied_body[{i}]"] for i in (1, 2, 3)] == [-3.0, 0.5, 9.0]


def test_rotation_stays_on_so3_for_long_fast_spins():
    """Pure rotation at ~10 rad/s for 1000 s (1e5 steps): drift well under 1e-9."""
    core = PlantCore(params(**ASYM))
    x = state(W=(6.0, -5.0, 7.0))
    u = inputs(tau=(0.0, 0.0, 0.0))
    for k in range(100_000):
        x = core.step(0.01 * k, 0.01, x, u)
    assert orthonormality_error(x[0:9]) < 1e-9


@pytest.mark.parametrize("name, value, words", [
    ("M", 0.0, "mass must be > 0"),
    ("M", -1.0, "mass must be > 0"),
    ("M", math.nan, "not finite"),
    ("I[3,3]", -2.0, "not positive definite"),
    ("I[1,2]", 5.0, "not positive definite"),
    ("R0[1,1]", 2.0, "not orthonormal"),
    ("max_substep", 0.0, "must be > 0"),
])
def test_bad_parameters_name_the_parameter(name, value, words):
    with pytest.raises(ParameterError) as e:
        PlantCore(params(**{name: value}))
    assert e.value.name == name.split("[")[0] or e.value.name == name
    assert words in str(e.value)


def test_reflection_is_not_a_rotation():
    with pytest.raises(ParameterError, match="reflection"):
        PlantCore(params(**{"R0[3,3]": -1.0}))


def test_nearly_orthonormal_R0_is_projected():
    R = list(exp_so3((0.4, 0.1, -0.7)))
    R = [round(r, 7) for r in R]  # 7 digits, as typed in a table
    core = PlantCore(params(**{f"R0[{i + 1},{j + 1}]": R[3 * i + j] for i in range(3) for j in range(3)}))
    assert orthonormality_error(core.R0) < 1e-15
    assert np.abs(np.array(core.R0) - R).max() < 1e-6


def test_divergence_is_a_model_error_not_a_crash():
    core = PlantCore(params())
    with pytest.raises(ModelError, match="diverged|non-finite"):
        core.step(0.0, 1.0, state(), inputs(tau=(1e306, 1e306, 0.0)))


def test_world_velocity_matches_the_body_velocity_rotated():
    R = mat_mul(exp_so3((0.0, 0.0, 0.5)), exp_so3((0.2, 0.0, 0.0)))
    y = PlantCore(params()).outputs(0.0, state(R, V=(1.0, 2.0, 3.0)), inputs())
    assert np.allclose(y[12:15], mat_vec(R, (1.0, 2.0, 3.0)))
