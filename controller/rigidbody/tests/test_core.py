"""Unit tests of the rigid-body controller core: the linearization of y'' (relative degree 2),
the (s + p)^3 gains, the attitude error on SO(3) and its Lyapunov function."""
import math

import numpy as np
import pytest

from fltrack.contract import ParameterError
from fltrack.geometry import exp_so3, mat_mul
from fltrack.rigidbody_controller.core import RigidBodyControllerCore, repeated_pole_coefficients
from fltrack.rigidbody_controller.interface import INTERFACE
from fltrack.rigidbody_plant.core import RigidBodyPlantCore
from fltrack.rigidbody_plant.interface import INTERFACE as PLANT

NOMINAL = {"M0": 1.7, "buoyancy0": 11.0, "drag0_body[1]": 0.4, "drag0_body[2]": 0.7,
           "drag0_body[3]": 1.3, "g": 9.81}
ACTUAL = {"M": 1.7, "buoyancy": 11.0, "drag_body[1]": 0.4, "drag_body[2]": 0.7,
          "drag_body[3]": 1.3, "g": 9.81, "I[1,1]": 1.0, "I[2,2]": 1.5, "I[3,3]": 2.2,
          "I[1,2]": 0.1, "I[1,3]": -0.05, "I[2,3]": 0.2}


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def plant(**kw):
    p = {n: PLANT.var(n).start for n in PLANT.parameters}
    p.update(kw)
    return RigidBodyPlantCore(p)


def measured(R, o, V, W, target):
    v = np.array(R).reshape(3, 3) @ V
    return list(o) + list(R) + list(v) + list(W) + [float(a) for a in target]


def test_repeated_pole_coefficients_are_hurwitz_with_the_pole():
    a0, a1, a2 = repeated_pole_coefficients(2.5)
    assert np.allclose(np.roots([1.0, a2, a1, a0]), -2.5, atol=1e-4)


def test_the_force_linearizes_y_second_derivative():
    """With the nominal model (mass, buoyancy, drag) and no disturbance, the plant's own
    derivatives give y'' = -a2 y' - a1 y - a0 int(y) for the commanded force, at any attitude
    and angular velocity: the decoupling matrix R / M0 is invertible everywhere."""
    ctrl = RigidBodyControllerCore(params(pole=1.7, **NOMINAL))
    body = plant(**ACTUAL)
    rng = np.random.default_rng(3)
    for _ in range(20):
        R = exp_so3(tuple(rng.uniform(-3, 3, 3)))
        o, V, W = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        target = rng.normal(size=9)
        xI = list(rng.normal(size=3))
        u = measured(R, o, V, W, target)
        out = ctrl.outputs(0.0, xI, u)
        F, tau = out[0:3], out[3:6]
        d = body.derivatives(0.0, list(R) + list(o) + list(V) + list(W),
                             list(F) + list(tau) + [0.0] * 6)
        Rm, Rd = np.array(R).reshape(3, 3), np.array(d[0:9]).reshape(3, 3)
        oddot = Rd @ V + Rm @ np.array(d[12:15])          # d/dt (R V)
        y = o - target[0:3]
        yd = Rm @ V - target[3:6]
        a0, a1, a2 = ctrl.a
        want = -a2 * yd - a1 * y - a0 * np.array(xI)
        assert np.allclose(oddot - target[6:9], want, atol=1e-11)
        assert np.allclose(out[6:9], y) and out[9:12] == xI


def test_the_integral_state_steps_exactly():
    ctrl = RigidBodyControllerCore(params())
    u = measured((1, 0, 0, 0, 1, 0, 0, 0, 1), (1.0, 2.0, 3.0), (0, 0, 0), (0, 0, 0),
                 (0.5, 0.5, 0.5, 0, 0, 0, 0, 0, 0))
    assert ctrl.step(0.0, 0.25, [1.0, 0.0, -1.0], u) == [1.125, 0.375, -0.375]
    assert ctrl.derivatives(0.0, [0.0] * 3, u) == [0.5, 1.5, 2.5]


def test_attitude_error_and_psi_on_so3():
    """e_R = vee(Rd^T R - R^T Rd) / 2 = sin(angle) n and Psi = 1 - cos(angle) for
    R = Rd exp(angle n^)."""
    Rd = exp_so3((0.2, -0.4, 1.0))
    ctrl = RigidBodyControllerCore(params(**{f"Rd[{i + 1},{j + 1}]": Rd[3 * i + j]
                                             for i in range(3) for j in range(3)}))
    n = np.array([1.0, 2.0, -2.0]) / 3.0
    for angle in (0.0, 0.3, 1.5, 2.9, math.pi):
        R = mat_mul(Rd, exp_so3(tuple(angle * n)))
        eR, psi = ctrl.attitude_error(R)
        assert np.allclose(eR, math.sin(angle) * n, atol=1e-12)
        assert abs(psi - (1.0 - math.cos(angle))) < 1e-12


def test_lyapunov_function_decreases_as_minus_k_omega_omega_squared():
    """W = k_R Psi + Omega . I Omega / 2 along the closed attitude loop (true inertia I, not
    known to the law): dW/dt = -k_Omega |Omega|^2, checked against the plant's derivatives."""
    ctrl = RigidBodyControllerCore(params(k_R=3.0, k_Omega=2.0))
    body = plant(**ACTUAL)
    I = np.array(body.I).reshape(3, 3)
    rng = np.random.default_rng(5)
    for _ in range(20):
        R = exp_so3(tuple(rng.uniform(-3, 3, 3)))
        W = rng.normal(size=3)
        u = measured(R, (0, 0, 0), (0, 0, 0), W, [0.0] * 9)
        tau = ctrl.outputs(0.0, [0.0] * 3, u)[3:6]
        d = body.derivatives(0.0, list(R) + [0.0] * 6 + list(W), [0.0] * 3 + list(tau) + [0.0] * 6)
        eR, _ = ctrl.attitude_error(R)
        # dPsi/dt = e_R . Omega (Rd constant), d(Omega . I Omega / 2)/dt = Omega . I Omega'
        dpsi = -0.5 * np.trace(np.array(d[0:9]).reshape(3, 3))
        assert abs(dpsi - np.dot(eR, W)) < 1e-12
        dW = 3.0 * dpsi + W @ I @ np.array(d[15:18])
        assert abs(dW + 2.0 * W @ W) < 1e-11


def test_attitude_converges_from_a_large_angle():
    """From 170 degrees away the closed attitude loop (plant core, default gains, I = diag(1,
    1, 2)) reaches Psi < 1e-6 within 15 s: the slowest local mode is the third axis,
    2 s^2 + 4 s + 4 = 0, rate 1 1/s, so Psi ~ angle^2 / 2 decays as exp(-2 t).  The
    Lyapunov function k_R Psi + Omega . I Omega / 2 does not increase (sampled every 0.5 s;
    the torque is held over each 10 ms step, which the bound 1e-9 absorbs)."""
    ctrl = RigidBodyControllerCore(params())
    body = plant()
    R0 = exp_so3(tuple(math.radians(170.0) * np.array([2.0, -1.0, 2.0]) / 3.0))
    x = list(R0) + [0.0] * 9
    I = np.array(body.I).reshape(3, 3)
    psis, lyap = [], []
    for k in range(1500):
        y = body.outputs(0.0, x, [0.0] * 12)
        u = y[0:3] + y[3:12] + y[12:15] + y[18:21] + [0.0] * 9
        out = ctrl.outputs(0.0, [0.0] * 3, u)
        psis.append(out[15])
        lyap.append(4.0 * out[15] + 0.5 * np.array(x[15:18]) @ I @ np.array(x[15:18]))
        x = body.step(0.01 * k, 0.01, x, [0.0] * 3 + list(out[3:6]) + [0.0] * 6)
    assert psis[0] > 1.9 and psis[-1] < 1e-6
    assert all(b <= a + 1e-9 for a, b in zip(lyap[::50], lyap[50::50]))


@pytest.mark.parametrize("values, words", [
    ({"M0": -1.0}, ["parameter 'M0'", "must be > 0"]),
    ({"pole": 0.0}, ["parameter 'pole'", "must be > 0"]),
    ({"k_R": 0.0}, ["parameter 'k_R'", "must be > 0"]),
    ({"k_Omega": -2.0}, ["parameter 'k_Omega'", "must be > 0"]),
    ({"buoyancy0": -1.0}, ["parameter 'buoyancy0'", ">= 0"]),
    ({"drag0_body[3]": -1.0}, ["parameter 'drag0_body[3]'", ">= 0"]),
    ({"Rd[2,2]": -1.0}, ["parameter 'Rd'", "not a rotation"]),
    ({"yI0[1]": float("inf")}, ["parameter 'yI0[1]'", "not finite"]),
])
def test_bad_parameters_are_named(values, words):
    with pytest.raises(ParameterError) as e:
        RigidBodyControllerCore(params(**values))
    assert all(w in str(e.value) for w in words), str(e.value)


def test_anti_windup_holds_the_integral_while_a_clipped_force_would_grow():
    """anti_windup = 1: with F_1 beyond +-force_max[1] and the integral pushing it further
    out (y_1 < 0: dF_1/dt = -M0 a0 y_1 > 0 at R = I), int(y) stops; with y of the other sign
    (pulling it back in) or inside the box it integrates; anti_windup = 0 always integrates."""
    box = {"force_max[1]": 1.0, "force_max[2]": 1.0, "force_max[3]": 1.0}
    aw = RigidBodyControllerCore(params(anti_windup=1, **box))
    plain = RigidBodyControllerCore(params(**box))
    I3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    far = measured(I3, (-5.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), [0.0] * 9)   # F_1 = 60 N
    assert aw.outputs(0.0, [0.0] * 3, far)[0] > 1.0
    assert aw.step(0.0, 0.1, [0.0] * 3, far) == [0.0] * 3
    assert aw.derivatives(0.0, [0.0] * 3, far) == [0.0] * 3
    assert plain.step(0.0, 0.1, [0.0] * 3, far) == [-0.5, 0.0, 0.0]
    # far, but the integral already large: F_1 = 60 - 8 * 10 < -1, and y_1 < 0 pulls it back
    assert aw.step(0.0, 0.1, [10.0, 0.0, 0.0], far) == [9.5, 0.0, 0.0]
    near = measured(I3, (-0.01, 0.0, 0.0), (0, 0, 0), (0, 0, 0), [0.0] * 9)   # F_1 = 0.12 N
    assert aw.step(0.0, 0.1, [0.0] * 3, near) == [-0.001, 0.0, 0.0]


@pytest.mark.parametrize("values, words", [
    ({"anti_windup": 3}, ["parameter 'anti_windup'", "unknown anti-windup mode"]),
    ({"force_max[1]": 0.0}, ["parameter 'force_max[1]'", "must be > 0"]),
])
def test_bad_anti_windup_parameters_are_named(values, words):
    with pytest.raises(ParameterError) as e:
        RigidBodyControllerCore(params(**values))
    assert all(w in str(e.value) for w in words), str(e.value)
