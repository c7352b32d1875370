"""Unit tests of the planar vehicle's core: its equations against closed-form solutions and
the paper's body-frame form, SO(2), the RK4 order, the parameter checks."""
import math

import numpy as np
import pytest

from fltrack.contract import ModelError, ParameterError
from fltrack.pvtol_plant.core import PvtolPlantCore
from fltrack.pvtol_plant.interface import INTERFACE

J2 = np.array([[0.0, -1.0], [1.0, 0.0]])   # Omega^ = omega J2


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def rot(th):
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def test_derivatives_are_the_papers_body_frame_equations():
    """dv/dt = R (V' + Omega^ V) with the paper's (4) V' = -Omega^ V + f e2/M - g R^T e2
    - C V + R^T Delta_chi, written independently here in the body frame."""
    rng = np.random.default_rng(3)
    M, J, g, c = 1.7, 0.8, 9.81, (0.3, 0.05)
    core = PvtolPlantCore(params(M=M, J=J, g=g, **{"drag_body[1]": c[0], "drag_body[2]": c[1]}))
    e2 = np.array([0.0, 1.0])
    for _ in range(30):
        x = list(rng.normal(size=6) * (10, 10, 3, 3, 4, 2))
        u = list(rng.normal(size=5) * (20, 3, 1, 1, 1))
        d = core.derivatives(0.0, x, u)
        R, w = rot(x[4]), x[5]
        V = R.T @ np.array(x[2:4])
        Vd = (-w * J2 @ V + u[0] / M * e2 - g * R.T @ e2 - np.diag(c) @ V
              + R.T @ np.array(u[2:4]))
        assert np.allclose(d[0:2], x[2:4])
        assert np.allclose(d[2:4], R @ (Vd + w * J2 @ V), atol=1e-12)
        assert d[4] == x[5]
        assert d[5] == pytest.approx(u[1] / J + u[4])


def test_outputs_rotation_is_on_so2_and_body_velocity_is_rt_v():
    core = PvtolPlantCore(params())
    for th in (-7.0, -1.0, 0.0, 0.3, math.pi, 12.5):
        x = [1.0, 2.0, 3.0, -4.0, th, 0.5]
        out = dict(zip(INTERFACE.outputs, core.outputs(0.0, x, [1.0, 0.0, 0.0, 0.0, 0.0])))
        R = np.array([[out["R[1,1]"], out["R[1,2]"]], [out["R[2,1]"], out["R[2,2]"]]])
        assert np.allclose(R.T @ R, np.eye(2), atol=1e-15) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose([out["V_body[1]"], out["V_body[2]"]], R.T @ np.array([3.0, -4.0]))
        assert out["theta"] == th and out["omega"] == 0.5


def test_constant_thrust_and_torque_are_integrated_exactly():
    """Without drag: with omega = tau = 0 the attitude is constant and the motion a parabola;
    with f = 0 the heading is theta0 + omega0 t + (tau/J + Delta_T) t^2 / 2.  Polynomials of
    degree 2, which RK4 integrates exactly (to rounding)."""
    th0, M, J = 0.4, 2.0, 0.5
    core = PvtolPlantCore(params(M=M, J=J, g=1.0, theta0=th0, **{"v0_world[1]": 1.0}))
    x = core.initial_state()
    u = [3.0, 0.0, 0.2, -0.1, 0.0]
    for k in range(100):
        x = core.step(0.01 * k, 0.01, x, u)
    t = 1.0
    acc = np.array([-math.sin(th0) * 3.0 / M + 0.2, math.cos(th0) * 3.0 / M - 1.0 - 0.1])
    assert np.allclose(x[0:2], np.array([t, 0.0]) + 0.5 * acc * t * t, atol=1e-12)
    assert np.allclose(x[2:4], np.array([1.0, 0.0]) + acc * t, atol=1e-12)
    core = PvtolPlantCore(params(J=J, g=0.0, theta0=th0, omega0=0.7))
    x = core.step(0.0, 1.0, core.initial_state(), [0.0, 0.3, 0.0, 0.0, 0.1])
    assert x[4] == pytest.approx(th0 + 0.7 + 0.5 * (0.3 / J + 0.1), abs=1e-12)
    assert x[5] == pytest.approx(0.7 + 0.3 / J + 0.1, abs=1e-12)


def test_drag_decays_the_body_velocity_exponentially_with_rk4_order():
    """f = 0, g = 0, omega = 0: V_i(t) = V_i(0) exp(-c_i t) along each body axis; the RK4
    error falls 16-fold when the substep halves."""
    c = (0.8, 0.2)
    th = 0.9
    v0 = rot(th) @ np.array([2.0, -3.0])
    errs = []
    for sub in (0.1, 0.05):
        core = PvtolPlantCore(params(g=0.0, theta0=th, max_substep=sub,
                                     **{"drag_body[1]": c[0], "drag_body[2]": c[1],
                                        "v0_world[1]": v0[0], "v0_world[2]": v0[1]}))
        x = core.step(0.0, 2.0, core.initial_state(), [0.0, 0.0, 0.0, 0.0, 0.0])
        V = rot(th).T @ np.array(x[2:4])
        errs.append(np.abs(V - np.array([2.0 * math.exp(-2 * c[0]), -3.0 * math.exp(-2 * c[1])])).max())
    assert errs[0] < 1e-5
    assert 12.0 < errs[0] / errs[1] < 20.0


def test_hover_is_an_equilibrium():
    core = PvtolPlantCore(params(M=1.3, g=9.81, **{"o0_world[1]": 4.0}))
    x0 = core.initial_state()
    x = core.step(0.0, 5.0, x0, [1.3 * 9.81, 0.0, 0.0, 0.0, 0.0])
    assert np.allclose(x, x0, atol=1e-12)


@pytest.mark.parametrize("name, value, words", [
    ("M", 0.0, "mass must be > 0"),
    ("J", -1.0, "moment of inertia must be > 0"),
    ("drag_body[2]", -0.1, "must be >= 0"),
    ("max_substep", 0.0, "the substep must be > 0"),
    ("theta0", math.nan, "not finite"),
])
def test_bad_parameters_are_named(name, value, words):
    with pytest.raises(ParameterError) as e:
        PvtolPlantCore(params(**{name: value}))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)


def test_a_diverging_state_is_a_model_error_not_nan():
    core = PvtolPlantCore(params())
    with pytest.raises(ModelError, match="diverged|non-finite"):
        core.step(0.0, 0.01, [0.0, 0.0, 1e300, 0.0, 0.0, 0.0], [1e308, 0.0, 0.0, 0.0, 0.0])


def test_limits_saturate_the_applied_commands_and_off_they_change_nothing():
    """limits: the rates and the applied outputs see f clipped to [thrust_min, thrust_max]
    and tau to +-torque_max; limits off (a box the commands leave): the commands act as they
    are, bit for bit."""
    box = {"thrust_min": 0.5, "thrust_max": 2.0, "torque_max": 0.3}
    on = PvtolPlantCore(params(limits=True, **box))
    off = PvtolPlantCore(params(limits=False, **box))
    x = [0.0, 0.0, 1.0, -1.0, 0.4, 0.2]
    for f, tau, fa, ta in ((5.0, -1.0, 2.0, -0.3), (0.1, 0.2, 0.5, 0.2), (1.0, 0.9, 1.0, 0.3)):
        u = [f, tau, 0.1, 0.0, 0.0]
        assert on.outputs(0.0, x, u)[-2:] == [fa, ta]
        assert on.derivatives(0.0, x, u) == off.derivatives(0.0, x, [fa, ta, 0.1, 0.0, 0.0])
        assert on.step(0.0, 0.05, x, u) == off.step(0.0, 0.05, x, [fa, ta, 0.1, 0.0, 0.0])
        assert off.outputs(0.0, x, u)[-2:] == [f, tau]


@pytest.mark.parametrize("values, name, words", [
    ({"thrust_min": 3.0, "thrust_max": 2.0}, "thrust_max", "must be > thrust_min"),
    ({"torque_max": 0.0}, "torque_max", "torque limit must be > 0"),
])
def test_bad_limits_are_named(values, name, words):
    with pytest.raises(ParameterError) as e:
        PvtolPlantCore(params(**values))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)
