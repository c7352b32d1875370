"""Unit tests of the unicycle controller core: the relative-degree-3 law with its extension."""
import math

import numpy as np
import pytest

from fltrack.contract import ModelError, ParameterError
from fltrack.unicycle_controller.core import (SPEED_BELOW, UnicycleControllerCore,
                                              repeated_pole_coefficients)
from fltrack.unicycle_controller.interface import INTERFACE
from fltrack.unicycle_plant.core import UnicyclePlantCore
from fltrack.unicycle_plant.interface import INTERFACE as PLANT


def params(**over):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(over)
    return p


def plant_params(**over):
    p = {n: PLANT.var(n).start for n in PLANT.parameters}
    p.update(over)
    return p


def test_repeated_pole_coefficients():
    a0, a1, a2, a3 = repeated_pole_coefficients(1.7)
    assert np.allclose(np.poly([-1.7] * 4), [1.0, a3, a2, a1, a0])


def reference(t):
    """A polynomial target p(t) and its derivatives 1-3 (jerk exact, not constant)."""
    c = np.array([[0.3, -0.2], [1.1, 0.4], [-0.25, 0.3], [0.05, -0.07], [0.01, 0.02]])
    pos = sum(c[k] * t ** k for k in range(5))
    vel = sum(k * c[k] * t ** (k - 1) for k in range(1, 5))
    acc = sum(k * (k - 1) * c[k] * t ** (k - 2) for k in range(2, 5))
    jerk = sum(k * (k - 1) * (k - 2) * c[k] * t ** (k - 3) for k in range(3, 5))
    return pos, vel, acc, jerk


def inputs(t, z):
    """Controller inputs from the joint state z = (o, theta, v, Omega, F, yI) at t."""
    o1, o2, th, v, W = z[0:5]
    c, s = math.cos(th), math.sin(th)
    pos, vel, acc, jerk = reference(t)
    return [o1, o2, c, -s, s, c, v * c, v * s, W, *pos, *vel, *acc, *jerk]


def test_law_linearizes_the_nominal_plant_y_triple_dot():
    """Close the loop with the nominal plant (M = M0, J = J0, no friction): the true y'''
    (central differences of the exact y'' = o'' - p2 along the joint flow) equals the law's
    w = -a3 y'' - a2 y' - a1 y - a0 int(y) at random states, an independent check of the
    derivation (the 2 F Omega / M0 and v Omega^2 terms included)."""
    M0, J0 = 1.6, 0.45
    ctrl = UnicycleControllerCore(params(M0=M0, J0=J0, pole=1.3))
    plant = UnicyclePlantCore(plant_params(M=M0, J=J0))
    a0, a1, a2, a3 = ctrl.a
    rng = np.random.default_rng(11)

    def flow(t, z):
        u = inputs(t, z)
        Fd, tau, _, y = ctrl.law(t, z[5:8], u)
        return np.array(plant.derivatives(t, z[0:5], [z[5], tau, 0, 0, 0]) + [Fd, *y])

    def ydd(t, z):
        dz = flow(t, z)
        th, v, W = z[2], z[3], z[4]
        odd = dz[3] * np.array([math.cos(th), math.sin(th)]) + v * W * np.array(
            [-math.sin(th), math.cos(th)])
        return odd - reference(t)[2]

    def rk4(t, z, h):
        k1 = flow(t, z)
        k2 = flow(t + h / 2, z + h / 2 * k1)
        k3 = flow(t + h / 2, z + h / 2 * k2)
        k4 = flow(t + h, z + h * k3)
        return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    for _ in range(20):
        t = float(rng.uniform(0, 3))
        z = np.concatenate([rng.normal(size=3), [rng.choice([-1, 1]) * rng.uniform(0.5, 2)],
                            rng.normal(size=4)])
        eps = 1e-4
        yddd = (ydd(t + eps, rk4(t, z, eps)) - ydd(t - eps, rk4(t, z, -eps))) / (2 * eps)
        pos, vel, acc, _ = reference(t)
        yv = z[0:2] - pos
        yd = z[3] * np.array([math.cos(z[2]), math.sin(z[2])]) - vel
        w = -a3 * ydd(t, z) - a2 * yd - a1 * yv - a0 * z[6:8]
        assert np.allclose(yddd, w, atol=1e-6 * (1 + np.abs(w).max())), (yddd, w)
        # the law's own model of y'' is the plant's
        assert np.allclose(ctrl.output_derivatives(t, z[5:8], inputs(t, z))[2], ydd(t, z))


def closed_loop_gap(p, h, T=4.0):
    """max over t of |y(t) - y_lin(t)| for the in-process loop (nominal plant, commands held
    over each step h), y_lin the linear error dynamics (s + p)^4 of int(y) from the initial
    (int y, y, y', y''); and the largest initial value."""
    from scipy.linalg import expm
    ctrl = UnicycleControllerCore(params(pole=p))
    plant = UnicyclePlantCore(plant_params(**{"o0_world[1]": 0.5, "theta0": 0.3, "v0": 1.2,
                                              "max_substep": h}))
    a0, a1, a2, a3 = ctrl.a
    A = np.zeros((4, 4))
    A[:3, 1:] = np.eye(3)
    A[3] = [-a0, -a1, -a2, -a3]
    xp, xc = plant.initial_state(), ctrl.initial_state()
    u = inputs(0.0, xp + xc)
    y0, yd0, ydd0 = ctrl.output_derivatives(0.0, xc, u)
    init = np.array([[xc[1], y0[0], yd0[0], ydd0[0]], [xc[2], y0[1], yd0[1], ydd0[1]]]).T
    worst = 0.0
    every = int(round(0.25 / h))
    for k in range(int(round(T / h))):
        t = k * h
        u = inputs(t, xp + xc)
        out = ctrl.outputs(t, xc, u)
        if k % every == 0:
            worst = max(worst, float(np.abs(np.array(out[3:5]) - (expm(A * t) @ init)[1]).max()))
        xc = ctrl.step(t, h, xc, u)
        xp = plant.step(t, h, xp, [out[0], out[1], 0, 0, 0])
    return worst, float(np.abs(init).max())


def test_closed_loop_error_follows_the_repeated_pole_to_first_order_in_h():
    """Nominal plant: y follows the linear (s + p)^4 error dynamics; the gap is the O(h)
    co-simulation error of holding the commands (halving h halves it: ratio 2 +- 20 %), and
    at h = 1e-3 it is below 1 % of the largest initial value."""
    g1, scale = closed_loop_gap(2.0, 1e-3)
    g2, _ = closed_loop_gap(2.0, 2e-3)
    assert g1 < 0.01 * scale
    assert 1.6 < g2 / g1 < 2.4


def test_zero_forward_speed_is_a_named_error():
    ctrl = UnicycleControllerCore(params(v_min=0.05))
    z = [0.0, 0.0, 0.7, 0.01, 0.2, 0.0, 0.0, 0.0]
    with pytest.raises(ModelError) as e:
        ctrl.outputs(2.5, z[5:8], inputs(0.0, z))
    assert str(e.value) == SPEED_BELOW % (0.01, 0.05, 2.5)
    assert "singular at zero forward speed" in str(e.value)
    z[3] = math.nan
    with pytest.raises(ModelError, match="forward speed is not finite at t = 1"):
        ctrl.step(1.0, 0.01, z[5:8], inputs(0.0, z))
    # reversing works: the law is symmetric in the sign of v
    z[3] = -0.8
    assert all(math.isfinite(v) for v in ctrl.outputs(0.0, z[5:8], inputs(0.0, z)))


@pytest.mark.parametrize("name, value", [("M0", 0.0), ("J0", -1.0), ("pole", 0.0),
                                         ("v_min", 0.0), ("max_substep", -1.0),
                                         ("F0", math.inf)])
def test_bad_parameters_name_the_parameter(name, value):
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        UnicycleControllerCore(params(**{name: value}))


def test_anti_windup_holds_the_force_state_and_freezes_the_integral():
    """Conditional integration, robot along e1 at 1 m/s, the target moving with it 1 m ahead
    (y = (-1, 0)) or behind (y = (1, 0)), y' = 0, F at a limit of [-0.5, 0.5] N: with p = 2,
    F' = M0 (-a3 F/M0 - a1 y1) = -8 F - 32 y1 and the integral's contribution to F' is
    -M0 a0 y1 = -16 y1.  At force_max with y1 = -1 both point out: F' = 0 and int(y) stops;
    at force_min with y1 = +1 the same; at force_max with y1 = +1 both point in: the law's
    rates.  Inside the box the rates are the law's; the substep's end stays in the box."""
    lim = dict(force_min=-0.5, force_max=0.5, torque_max=3.0)
    plain = UnicycleControllerCore(params(**lim))
    aw = UnicycleControllerCore(params(anti_windup=1, **lim))
    u = inputs(0.0, [0.0, 0.0, 0.0, 1.0, 0.0])
    u[11:17] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]           # target velocity (1, 0), no acc, jerk

    def at(y1, F):
        u[9], u[10] = -y1, 0.0                            # target_pos: y = (y1, 0)
        return plain.derivatives(0, [F, 0.0, 0.0], u), aw.derivatives(0, [F, 0.0, 0.0], u)

    d_plain, d_aw = at(-1.0, 0.5)
    assert d_plain == pytest.approx([28.0, -1.0, 0.0]) and d_aw == [0.0, 0.0, 0.0]
    d_plain, d_aw = at(1.0, -0.5)
    assert d_plain == pytest.approx([-28.0, 1.0, 0.0]) and d_aw == [0.0, 0.0, 0.0]
    d_plain, d_aw = at(1.0, 0.5)
    assert d_plain[0] < 0.0 and d_aw == d_plain
    d_plain, d_aw = at(-1.0, 0.1)
    assert d_aw == d_plain
    u[9] = 1.0
    x = aw.step(0.0, 0.05, [0.49, 0.0, 0.0], u)
    assert x[0] == 0.5 and plain.step(0.0, 0.05, [0.49, 0.0, 0.0], u)[0] > 0.5


@pytest.mark.parametrize("over, name, words", [
    ({"anti_windup": 3}, "anti_windup", "unknown anti-windup mode 3"),
    ({"force_min": 2.0, "force_max": 1.0}, "force_max", "must be > force_min"),
    ({"torque_max": -1.0}, "torque_max", "torque limit must be > 0"),
])
def test_bad_anti_windup_and_limits_name_the_parameter(over, name, words):
    with pytest.raises(ParameterError) as e:
        UnicycleControllerCore(params(**over))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)
