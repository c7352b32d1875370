"""Unit tests of the unicycle plant core: the no-slip dynamics, its constraint force, RK4."""
import math

import numpy as np
import pytest

from fltrack.contract import ModelError, ParameterError
from fltrack.unicycle_plant.core import UnicyclePlantCore
from fltrack.unicycle_plant.interface import INTERFACE


def params(**over):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(over)
    return p


def test_interface_layout():
    assert INTERFACE.n_states == 5
    assert INTERFACE.inputs == ["force", "torque", "dist_accel_world[1]", "dist_accel_world[2]",
                                "dist_angaccel"]
    assert len(INTERFACE.outputs) == 14


def test_derivatives_are_newton_with_the_no_slip_constraint():
    """Recompute dx/dt independently (numpy): M o'' = F_net e1 + lambda e2 + M Delta_chi with
    o' = v e1; the e2 component of o'' is v Omega (the constraint differentiated) and the
    constraint force output is the lambda that makes it so."""
    rng = np.random.default_rng(3)
    M, J, bv, Fr, vr, bW = 2.5, 0.7, 0.3, 0.4, 0.2, 0.6
    core = UnicyclePlantCore(params(M=M, J=J, b_v=bv, F_roll=Fr, v_roll=vr, b_Omega=bW))
    for _ in range(50):
        x = list(rng.normal(size=5) * [3, 3, 4, 2, 2])
        u = list(rng.normal(size=5) * [2, 2, 1, 1, 1])
        th, v, W = x[2], x[3], x[4]
        e1 = np.array([math.cos(th), math.sin(th)])
        e2 = np.array([-math.sin(th), math.cos(th)])
        d = np.array(u[2:4])
        Fnet = u[0] - M * bv * v - Fr * math.tanh(v / vr)
        dx = core.derivatives(0.0, x, u)
        assert np.allclose(dx[0:2], v * e1)
        assert dx[2] == pytest.approx(W)
        assert dx[4] == pytest.approx(u[1] / J - bW * W + u[4])
        out = core.outputs(0.0, x, u)
        lam = out[11]
        # o'' = v' e1 + v Omega e2 must equal (Fnet e1 + lam e2) / M + Delta_chi
        odd = dx[3] * e1 + v * W * e2
        assert np.allclose(odd, (Fnet * e1 + lam * e2) / M + d, atol=1e-12)


def test_constraint_force_matches_finite_differences_of_the_velocity():
    """lambda from the output against M e2 . dv_world/dt (central differences of the stepped
    velocity) - M Delta_chi . e2: the Lagrange multiplier of the constraint, measured."""
    core = UnicyclePlantCore(params(M=1.8, b_v=0.2, max_substep=1e-4))
    x = [0.5, -0.2, 0.3, 1.2, 0.8]
    u = [0.7, -0.4, 0.25, -0.6, 0.1]
    eps = 1e-4
    xp, xm = core.step(0.0, eps, x, u), None
    # backward in time: the same RK4 with a negative step
    xm = core.substep(0.0, -eps, x, u)
    vp = np.array(core.outputs(0, xp, u)[7:9])
    vm = np.array(core.outputs(0, xm, u)[7:9])
    acc = (vp - vm) / (2 * eps)
    th = x[2]
    e2 = np.array([-math.sin(th), math.cos(th)])
    lam_fd = 1.8 * (e2 @ acc - e2 @ np.array(u[2:4]))
    assert core.outputs(0, x, u)[11] == pytest.approx(lam_fd, rel=1e-7)
    assert core.outputs(0, x, u)[11] == pytest.approx(1.8 * (1.2 * 0.8 - e2 @ np.array(u[2:4])))


def test_no_lateral_velocity_and_r_on_so2():
    core = UnicyclePlantCore(params())
    rng = np.random.default_rng(1)
    x = [0.0, 0.0, 0.2, 1.0, 0.5]
    for k in range(200):
        u = list(rng.normal(size=5))
        x = core.step(0.01 * k, 0.01, x, u)
        o = core.outputs(0.01 * (k + 1), x, u)
        R = np.array(o[3:7]).reshape(2, 2)
        assert np.allclose(R.T @ R, np.eye(2), atol=1e-15) and np.linalg.det(R) == pytest.approx(1)
        lateral = R[:, 1] @ np.array(o[7:9])
        assert abs(lateral) < 1e-15 * (1 + abs(o[9]))


def test_unforced_motion_is_the_exact_circle_and_rk4_is_fourth_order():
    """F = tau = 0, no friction: v and Omega stay constant and o runs on the circle of radius
    v / Omega: o(t) = o0 + (v/W) (sin(th0 + W t) - sin th0, cos th0 - cos(th0 + W t))."""
    v, W, th0, T = 1.3, 0.9, 0.4, 5.0

    def err(substep):
        core = UnicyclePlantCore(params(v0=v, Omega0=W, theta0=th0, max_substep=substep))
        x = core.step(0.0, T, core.initial_state(), [0.0] * 5)
        exact = [v / W * (math.sin(th0 + W * T) - math.sin(th0)),
                 v / W * (math.cos(th0) - math.cos(th0 + W * T))]
        assert x[2] == pytest.approx(th0 + W * T, rel=1e-14)
        assert x[3] == v and x[4] == W
        return math.hypot(x[0] - exact[0], x[1] - exact[1])

    e1, e2 = err(0.1), err(0.05)
    assert e1 < 1e-5
    assert 13.0 < e1 / e2 < 19.0  # 2^4 = 16: fourth order


def test_kinetic_energy_balance():
    """The constraint force does no work: d/dt (M v^2 + J Omega^2) / 2 = F v + tau Omega
    (no friction, no disturbance), checked over a stepped run by the trapezoid rule."""
    core = UnicyclePlantCore(params(M=2.0, J=0.5, max_substep=1e-3))
    x = [0.0, 0.0, 0.0, 1.0, 0.2]
    ke = lambda x: 0.5 * (2.0 * x[3] ** 2 + 0.5 * x[4] ** 2)  # noqa: E731
    work = 0.0
    e0 = ke(x)
    h = 0.001
    for k in range(2000):
        t = k * h
        u = [math.sin(t), 0.3 * math.cos(2 * t), 0.0, 0.0, 0.0]
        p0 = u[0] * x[3] + u[1] * x[4]
        x1 = core.step(t, h, x, u)
        p1 = u[0] * x1[3] + u[1] * x1[4]
        work += 0.5 * h * (p0 + p1)
        x = x1
    assert ke(x) - e0 == pytest.approx(work, abs=1e-6)


def test_friction_decays_the_speed():
    core = UnicyclePlantCore(params(b_v=0.5, b_Omega=2.0, v0=2.0, Omega0=1.0))
    x = core.step(0.0, 1.0, core.initial_state(), [0.0] * 5)
    assert x[3] == pytest.approx(2.0 * math.exp(-0.5), rel=1e-8)
    assert x[4] == pytest.approx(math.exp(-2.0), rel=1e-8)


@pytest.mark.parametrize("name, value, words", [
    ("M", 0.0, "mass must be > 0"), ("J", -1.0, "yaw inertia must be > 0"),
    ("b_v", -0.1, "viscous friction rate must be >= 0"),
    ("F_roll", -1.0, "rolling resistance must be >= 0"),
    ("v_roll", 0.0, "speed scale must be > 0"), ("b_Omega", -2.0, "yaw friction rate"),
    ("max_substep", 0.0, "the substep must be > 0"), ("theta0", math.nan, "not finite"),
])
def test_bad_parameters_name_the_parameter(name, value, words):
    with pytest.raises(ParameterError) as e:
        UnicyclePlantCore(params(**{name: value}))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)


def test_divergence_is_a_model_error():
    core = UnicyclePlantCore(params())
    with pytest.raises(ModelError, match="diverged|non-finite"):
        core.step(0.0, 1.0, core.initial_state(), [1e308, 1e308, 0.0, 0.0, 0.0])


def test_limits_saturate_the_commands_that_act():
    """limits: F clipped to [force_min, force_max], tau to +-torque_max, in the dynamics and
    in the applied outputs; without limits the commands act unchanged."""
    x = [0.0, 0.0, 0.3, 1.0, 0.2]
    u = [5.0, -3.0, 0.0, 0.0, 0.0]
    free = UnicyclePlantCore(params(M=2.0, J=0.5))
    lim = UnicyclePlantCore(params(M=2.0, J=0.5, limits=True, force_min=-1.0, force_max=1.5,
                                   torque_max=0.4))
    assert free.derivatives(0, x, u)[3:5] == [2.5, -6.0]
    assert lim.derivatives(0, x, u)[3:5] == [0.75, -0.8]
    assert free.outputs(0, x, u)[12:14] == [5.0, -3.0]
    assert lim.outputs(0, x, u)[12:14] == [1.5, -0.4]
    assert lim.outputs(0, x, [-5.0, 0.1, 0, 0, 0])[12:14] == [-1.0, 0.1]


@pytest.mark.parametrize("over, name, words", [
    ({"force_min": 1.0, "force_max": 1.0}, "force_max", "must be > force_min"),
    ({"torque_max": 0.0}, "torque_max", "torque limit must be > 0"),
])
def test_bad_limits_name_the_parameter(over, name, words):
    with pytest.raises(ParameterError) as e:
        UnicyclePlantCore(params(**over))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)
