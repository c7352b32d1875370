"""Unit tests of the fully actuated rigid body's core (eqs. 2-5 with three forces)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fltrack.contract import ParameterError
from fltrack.geometry import exp_so3, orthonormality_error
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE as QUAD
from fltrack.rigidbody_plant.core import RigidBodyPlantCore
from fltrack.rigidbody_plant.interface import INTERFACE

ASYM = {"I[1,1]": 1.0, "I[2,2]": 1.5, "I[3,3]": 2.2, "I[1,2]": 0.1, "I[1,3]": -0.05, "I[2,3]": 0.2}


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def inputs(F=(0.0, 0.0, 0.0), tau=(0.0, 0.0, 0.0), dchi=(0.0, 0.0, 0.0), dT=(0.0, 0.0, 0.0)):
    return [*F, *tau, *dchi, *dT]


def state(R=None, o=(0, 0, 0), V=(0, 0, 0), W=(0, 0, 0)):
    R = R if R is not None else exp_so3((0.3, -0.2, 0.5))
    return list(R) + [float(v) for v in (*o, *V, *W)]


DRAG = {"drag_body[1]": 0.4, "drag_body[2]": 0.7, "drag_body[3]": 1.3}


def test_derivatives_match_the_model():
    """(2)-(5) against numpy: -W x V + (F - d o V)/M + R^T (Delta_chi + (B/M - g) e3)."""
    core = RigidBodyPlantCore(params(M=2.0, g=9.81, buoyancy=12.0, **ASYM, **DRAG))
    R = exp_so3((0.3, -0.2, 0.5))
    V, W = np.array([1.0, -2.0, 0.5]), np.array([0.4, -0.3, 1.1])
    F, tau = np.array([3.0, -1.0, 2.5]), np.array([0.2, -0.1, 0.3])
    dchi, dT = np.array([0.5, 0.1, -0.2]), np.array([0.01, 0.02, -0.03])
    d = np.array(core.derivatives(0.0, state(R, (1, 2, 3), V, W), inputs(F, tau, dchi, dT)))
    Rm = np.array(R).reshape(3, 3)
    What = np.array([[0, -W[2], W[1]], [W[2], 0, -W[0]], [-W[1], W[0], 0]])
    I = np.array(core.I).reshape(3, 3)
    drag = np.array([0.4, 0.7, 1.3])
    assert np.allclose(d[0:9], (Rm @ What).ravel(), atol=1e-14)
    assert np.allclose(d[9:12], Rm @ V, atol=1e-14)
    Vd = -np.cross(W, V) + (F - drag * V) / 2.0 + Rm.T @ (dchi + (12.0 / 2.0 - 9.81) * np.array([0, 0, 1]))
    assert np.allclose(d[12:15], Vd, atol=1e-13)
    Wd = np.linalg.solve(I, np.cross(I @ W, W) + tau) + dT
    assert np.allclose(d[15:18], Wd, atol=1e-13)


def test_neutral_buoyancy_by_default_and_free_motion_conserves_momentum():
    """Defaults: buoyancy = M g, no drag.  With no force the centre of mass moves in a straight
    line at constant speed and the angular momentum R I Omega is constant (torque-free), while
    R stays on SO(3)."""
    core = RigidBodyPlantCore(params(**ASYM))
    x0 = state(V=(0.3, -0.2, 0.1), W=(1.5, -2.0, 2.5))
    x = x0
    for k in range(200):
        x = core.step(0.01 * k, 0.01, x, inputs())
    R0, R1 = np.array(x0[0:9]).reshape(3, 3), np.array(x[0:9]).reshape(3, 3)
    I = np.array(core.I).reshape(3, 3)
    assert np.allclose(R1 @ I @ x[15:18], R0 @ I @ x0[15:18], atol=1e-7)
    assert np.allclose(x[9:12], R0 @ np.array(x0[12:15]) * 2.0, atol=1e-9)
    assert orthonormality_error(x[0:9]) < 1e-13


def test_rkmk4_is_fourth_order_against_a_tight_reference():
    core = RigidBodyPlantCore(params(**ASYM, **DRAG, buoyancy=5.0, max_substep=1.0))
    u = inputs(F=(0.5, -0.3, 1.0), tau=(0.3, -0.5, 0.2), dchi=(0.2, 0.0, 0.1), dT=(0.1, 0.0, -0.1))
    x0 = state(W=(2.0, -1.0, 3.0), V=(1.0, 0.0, -1.0))
    sol = solve_ivp(lambda t, x: core.derivatives(t, list(x), u), (0, 1.0), x0, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    ref = sol.y[:, -1]
    errs = []
    for n in (20, 40, 80):
        x = x0
        for k in range(n):
            x = core.step(k / n, 1.0 / n, x, u)
        errs.append(np.abs(np.array(x) - ref).max())
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(14.0 < r < 18.0 for r in ratios), (errs, ratios)   # 2^4 = 16


def test_shares_the_quadrotor_integrator():
    """A thrust along body e3 with weight and no buoyancy is the quadrotor plant: the two cores
    (one RKMK4 in fltrack.rigid_body) agree to rounding."""
    q = {n: QUAD.var(n).start for n in QUAD.parameters}
    q.update(ASYM, g=9.81, M=1.5)
    quad = PlantCore(q)
    body = RigidBodyPlantCore(params(**ASYM, g=9.81, M=1.5, buoyancy=0.0))
    x0 = state(V=(0.3, -0.2, 0.1), W=(1.5, -2.0, 2.5))
    xq = xb = x0
    for k in range(100):
        xq = quad.step(0.01 * k, 0.01, xq, [14.0, 0.1, -0.2, 0.3, 0.5, 0.0, -0.1, 0.0, 0.1, 0.0])
        xb = body.step(0.01 * k, 0.01, xb, inputs((0.0, 0.0, 14.0), (0.1, -0.2, 0.3),
                                                  (0.5, 0.0, -0.1), (0.0, 0.1, 0.0)))
    assert np.abs(np.array(xq) - np.array(xb)).max() < 1e-12


def test_drag_decays_the_velocity_exponentially():
    """No force, no rotation, drag d along body axis 1: V1(t) = V1(0) exp(-d t / M)."""
    core = RigidBodyPlantCore(params(M=2.0, **DRAG))
    x = state(R=(1, 0, 0, 0, 1, 0, 0, 0, 1), V=(1.0, 0.0, 0.0))
    for k in range(100):
        x = core.step(0.01 * k, 0.01, x, inputs())
    assert abs(x[12] - np.exp(-0.4 * 1.0 / 2.0)) < 1e-10


@pytest.mark.parametrize("values, words", [
    ({"M": 0.0}, ["parameter 'M'", "mass must be > 0"]),
    ({"I[3,3]": 0.0}, ["parameter 'I'", "not positive definite"]),          # singular
    ({"I[1,2]": 5.0}, ["parameter 'I'", "not positive definite"]),
    ({"buoyancy": -1.0}, ["parameter 'buoyancy'", ">= 0"]),
    ({"drag_body[2]": -0.1}, ["parameter 'drag_body[2]'", ">= 0"]),
    ({"R0[1,1]": 0.5}, ["parameter 'R0'", "not orthonormal"]),
    ({"max_substep": 0.0}, ["parameter 'max_substep'", "must be > 0"]),
    ({"g": float("nan")}, ["parameter 'g'", "not finite"]),
])
def test_bad_parameters_are_named(values, words):
    with pytest.raises(ParameterError) as e:
        RigidBodyPlantCore(params(**values))
    assert all(w in str(e.value) for w in words), str(e.value)


def test_limits_clip_the_applied_force_and_torque_per_axis():
    """limits on: each force component clipped to +-force_max[i], each torque to
    +-torque_max[i] (outputs and dynamics); off (the default): the commands unchanged, the
    step bit-identical to that of the commands."""
    box = {"force_max[1]": 1.0, "force_max[2]": 2.0, "force_max[3]": 3.0,
           "torque_max[1]": 0.1, "torque_max[2]": 0.2, "torque_max[3]": 0.3}
    on = RigidBodyPlantCore(params(limits=True, **box))
    off = RigidBodyPlantCore(params(**box))
    u = inputs(F=(5.0, -5.0, 2.5), tau=(-1.0, 0.15, 1.0))
    clipped = inputs(F=(1.0, -2.0, 2.5), tau=(-0.1, 0.15, 0.3))
    x0 = state(W=(0.5, -0.2, 0.1))
    assert on.outputs(0.0, x0, u)[-6:] == clipped[0:6]
    assert off.outputs(0.0, x0, u)[-6:] == u[0:6]
    assert on.step(0.0, 0.1, x0, u) == off.step(0.0, 0.1, x0, clipped)
    assert on.derivatives(0.0, x0, u) == off.derivatives(0.0, x0, clipped)


@pytest.mark.parametrize("name", ["force_max[2]", "torque_max[3]"])
def test_bad_limits_are_named_even_when_off(name):
    with pytest.raises(ParameterError) as e:
        RigidBodyPlantCore(params(**{name: 0.0}))
    assert f"parameter '{name}'" in str(e.value) and "limit must be > 0" in str(e.value)
