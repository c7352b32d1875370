"""Unit tests of the planar controller core (eqs. 21-24, d = 2): the law linearizes the
nominal plant exactly (checked against an independent body-frame derivation), its y'' and
y''' are the time derivatives along the plant's flow, the singularity and bad parameters are
named errors, and the in-process closed loop follows (s + p)^5."""
import math

import numpy as np
import pytest

from fltrack.contract import ModelError, ParameterError
from fltrack.controller.core import repeated_pole_coefficients
from fltrack.pvtol_controller.core import PvtolControllerCore
from fltrack.pvtol_controller.interface import INTERFACE
from fltrack.pvtol_plant.core import PvtolPlantCore
from fltrack.pvtol_plant.interface import INTERFACE as PLANT
from fltrack.testing import linear_response

J2 = np.array([[0.0, -1.0], [1.0, 0.0]])
E2 = np.array([0.0, 1.0])


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def plant_params(**kw):
    p = {n: PLANT.var(n).start for n in PLANT.parameters}
    p.update(kw)
    return p


def rot(th):
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def controller_inputs(xp, target):
    """The controller's inputs from a plant state (o, v, theta, omega) and the target's
    derivatives 0..4 (2-vectors)."""
    o1, o2, v1, v2, th, w = xp
    R = rot(th)
    return [o1, o2, *R.ravel(), v1, v2, w] + [float(c) for p in target for c in p]


@pytest.mark.parametrize("g, c0", [(9.81, 0.0), (0.0, 0.4), (1.0, 0.15)])
def test_law_linearizes_the_nominal_plant_exactly(g, c0):
    """Apply the law's (f'', tau) to the nominal plant (its own omega') and recompute y''''
    in the body frame, independently of the core's world-frame algebra:
        a = e2 f/M0 - c0 V, V' = -omega J V + a - g R^T e2, a' = e2 f'/M0 - c0 V',
        V'' = -omega' J V - omega J V' + a' + g omega J R^T e2, a'' = e2 f''/M0 - c0 V'',
        y'''' = R (omega' J a - omega^2 a + 2 omega J a' + a'') - p4
    which must equal -a4 y''' - a3 y'' - a2 y' - a1 y - a0 int(y)."""
    rng = np.random.default_rng(11)
    M0, J0 = 1.7, 0.6
    ctrl = PvtolControllerCore(params(M0=M0, J0=J0, g=g, drag0=c0, pole=2.0))
    plant = PvtolPlantCore(plant_params(M=M0, J=J0, g=g, **{"drag_body[1]": c0,
                                                           "drag_body[2]": c0}))
    a0, a1, a2, a3, a4 = ctrl.a
    for _ in range(50):
        xp = list(rng.normal(size=6) * (5, 5, 2, 2, 3, 1.5))
        target = [rng.normal(size=2) for _ in range(5)]
        u = controller_inputs(xp, target)
        x = [float(rng.uniform(2, 30)) * rng.choice([-1, 1]), float(rng.normal() * 5),
             *rng.normal(size=2)]
        fdd, tau, y = ctrl.law(0.0, x, u)
        wd = plant.derivatives(0.0, xp, [x[0], tau, 0.0, 0.0, 0.0])[5]
        f, fd = x[0], x[1]
        R, w = rot(xp[4]), xp[5]
        V = R.T @ np.array(xp[2:4])
        a = E2 * f / M0 - c0 * V
        Vd = -w * J2 @ V + a - g * R.T @ E2
        ad = E2 * fd / M0 - c0 * Vd
        Vdd = -wd * J2 @ V - w * J2 @ Vd + ad + g * w * J2 @ R.T @ E2
        add = E2 * fdd / M0 - c0 * Vdd
        p = target
        yv = np.array(xp[0:2]) - p[0]
        yd = np.array(xp[2:4]) - p[1]
        ydd = R @ a - g * E2 - p[2]
        yddd = R @ (w * J2 @ a + ad) - p[3]
        ydddd = R @ (wd * J2 @ a - w * w * a + 2 * w * J2 @ ad + add) - p[4]
        v = -a4 * yddd - a3 * ydd - a2 * yd - a1 * yv - a0 * np.array(x[2:4])
        assert np.allclose(ydddd, v, atol=1e-9 * (1 + np.abs(v).max()))
        assert np.allclose(y, yv)
        assert np.allclose(ctrl.output_derivatives(0.0, x, u)[2:4], [ydd, yddd])


def test_y2_and_y3_are_the_derivatives_along_the_flow():
    """Finite differences along the nominal plant's flow (f' and tau held, f'' = 0): the core's
    y' and y'' are the central differences of its y and y' (error O(dt^2))."""
    M0, c0, g = 1.3, 0.25, 1.0
    ctrl = PvtolControllerCore(params(M0=M0, g=g, drag0=c0))
    plant = PvtolPlantCore(plant_params(M=M0, g=g, **{"drag_body[1]": c0, "drag_body[2]": c0}))
    xp0 = [1.0, -2.0, 0.7, 0.3, 0.6, -0.4]
    f0, fd = 2.5, 0.8
    target = [np.zeros(2)] * 5

    def at(s):
        # plant and thrust advanced by s from the start with f = f0 + fd t, tau = 0.2
        xp, n = list(xp0), 200
        for k in range(n):
            xp = plant.step(0.0, s / n, xp, [f0 + fd * (k + 0.5) * s / n, 0.2, 0.0, 0.0, 0.0])
        return ctrl.output_derivatives(0.0, [f0 + fd * s, fd, 0.0, 0.0],
                                       controller_inputs(xp, target))
    dt = 1e-3
    mid, ahead, back = at(0.0), at(dt), at(-dt)
    for k in (1, 2, 3):
        fdiff = (np.array(ahead[k - 1]) - np.array(back[k - 1])) / (2 * dt)
        assert np.allclose(fdiff, mid[k], atol=1e-5), (k, fdiff, mid[k])


def test_nominal_closed_loop_follows_the_pole_dynamics():
    """The cores in a loop (fine steps, a fixed target at the start point): y is the
    (s + p)^5 response from y''(0) = R(0) e2 f(0)/M0 - g e2 = 0.5 e2 (upright, f(0) = 1.5 g M).
    (Upside down towards a fixed target the thrust vector R e2 f = M0 (y'' + g e2) would stay
    on the e2 axis and pass through 0: the singularity; the moving target of the scenarios
    gives it a horizontal part.)"""
    g, pole, h = 1.0, 3.0, 0.002
    ctrl = PvtolControllerCore(params(g=g, pole=pole, f0=1.5, max_substep=h))
    plant = PvtolPlantCore(plant_params(g=g, theta0=0.0, max_substep=h))
    xp, xc = plant.initial_state(), ctrl.initial_state()
    target = [np.zeros(2)] * 5
    ts, ys = [], []
    for k in range(2500):
        u = controller_inputs(xp, target)
        _, tau, y = ctrl.law(k * h, xc, u)
        ts.append(k * h)
        ys.append(y)
        xc = ctrl.step(k * h, h, xc, u)
        xp = plant.step(k * h, h, xp, [xc[0], tau, 0.0, 0.0, 0.0])
    y_lin = linear_response(repeated_pole_coefficients(pole), [0, 0, 0, 0.5, 0], np.array(ts))
    ys = np.array(ys)
    assert np.abs(ys[:, 1] - y_lin).max() < 0.02 * np.abs(y_lin).max()
    assert np.abs(ys[:, 0]).max() < 1e-9


def test_thrust_below_f_min_is_a_named_error():
    ctrl = PvtolControllerCore(params(f_min=0.01))
    u = controller_inputs([0.0] * 6, [np.zeros(2)] * 5)
    with pytest.raises(ModelError, match=r"thrust \|f\| = 0.005 N fell below f_min = 0.01 N at t = 2"):
        ctrl.law(2.0, [0.005, 0.0, 0.0, 0.0], u)
    with pytest.raises(ModelError, match="not finite"):
        ctrl.law(2.0, [math.nan, 0.0, 0.0, 0.0], u)


def test_a_step_through_zero_thrust_is_a_named_error():
    """f = 0.5 N falling at 100 N/s: the 10 ms step would end below zero."""
    ctrl = PvtolControllerCore(params(f_min=1e-3, g=0.0))
    u = controller_inputs([0.0] * 6, [np.zeros(2)] * 5)
    with pytest.raises(ModelError, match="crossed zero|below f_min|RK4 stage"):
        ctrl.step(1.0, 0.01, [0.5, -100.0, 0.0, 0.0], u)


@pytest.mark.parametrize("values, name, words", [
    ({"M0": 0.0}, "M0", "nominal mass must be > 0"),
    ({"J0": -2.0}, "J0", "nominal moment of inertia must be > 0"),
    ({"drag0": -0.1}, "drag0", "must be >= 0"),
    ({"pole": -1.0}, "pole", "must be > 0"),
    ({"f0": 1e-4}, "f0", "below f_min"),
    ({"use_coefficients": True, "a0": 1.0, "a1": 1.0, "a2": 1.0, "a3": 1.0, "a4": 1.0},
     "a0..a4", "not Hurwitz"),
    ({"yI0[2]": math.inf}, "yI0[2]", "not finite"),
])
def test_bad_parameters_are_named(values, name, words):
    with pytest.raises(ParameterError) as e:
        PvtolControllerCore(params(**values))
    assert f"parameter '{name}'" in str(e.value) and words in str(e.value)


def test_given_hurwitz_coefficients_are_used():
    a = repeated_pole_coefficients(3.0)
    ctrl = PvtolControllerCore(params(use_coefficients=True,
                                      **{f"a{k}": a[k] for k in range(5)}))
    assert ctrl.a == a


def test_the_fmu_bundles_the_quadrotor_controller_it_inherits_from():
    """A block may import another block's module (fltrack/build/bundle.py): the planar
    controller's FMU carries controller/core.py (and what it imports), nothing else of it."""
    from fltrack.build.bundle import bundle_sources
    files = bundle_sources("pvtol_controller")
    assert {"controller/core.py", "controller/interface.py", "controller/__init__.py",
            "pvtol_plant/interface.py", "pvtol_controller/core.py"} <= set(files)
    assert "controller/fmi2.py" not in files and "pvtol_plant/core.py" not in files


def test_anti_windup_sensitivities_are_the_laws_derivatives_along_y():
    """The integrator's contribution that conditional integration tests (u . dQ for f'',
    -J0 (n . dQ)/f for tau, dQ = -M0 a0 y) is the directional derivative of the law's
    (f'', tau) with respect to int(y) along d int(y)/dt = y (central differences)."""
    rng = np.random.default_rng(5)
    ctrl = PvtolControllerCore(params(M0=1.4, J0=0.7, pole=2.0))
    for _ in range(20):
        xp = list(rng.normal(size=6) * (5, 5, 2, 2, 3, 1.5))
        u = controller_inputs(xp, [rng.normal(size=2) for _ in range(5)])
        x = [float(rng.uniform(2, 10)), float(rng.normal()), *rng.normal(size=2)]
        fdd, tau, y = ctrl.law(0.0, x, u)
        eps = 1e-6
        up = ctrl.law(0.0, [x[0], x[1], x[2] + eps * y[0], x[3] + eps * y[1]], u)
        dn = ctrl.law(0.0, [x[0], x[1], x[2] - eps * y[0], x[3] - eps * y[1]], u)
        d_fdd, d_tau = (up[0] - dn[0]) / (2 * eps), (up[1] - dn[1]) / (2 * eps)
        R = rot(xp[4])
        dQ = -ctrl.M0 * ctrl.a[0] * np.array(y)
        assert d_fdd == pytest.approx(R[:, 1] @ dQ, rel=1e-6, abs=1e-6)
        assert d_tau == pytest.approx(-ctrl.J0 * (R[:, 0] @ dQ) / x[0], rel=1e-6, abs=1e-6)


def test_anti_windup_holds_the_thrust_in_its_box_and_freezes_the_integrator():
    """anti_windup = 1: a thrust at thrust_max with f' pointing out stops (df/dt = 0) and
    f' decays; with the torque command beyond its limit the integrator, whose contribution
    pushes a command further out here, is frozen; off, the rates are the plain law's."""
    box = {"thrust_min": 0.5, "thrust_max": 2.0, "torque_max": 0.3}
    on = PvtolControllerCore(params(anti_windup=1, **box))
    off = PvtolControllerCore(params(anti_windup=0, **box))
    u = controller_inputs([1.0, -1.0, 0.0, 0.0, 0.2, 0.0], [np.zeros(2)] * 5)
    d = on.derivatives(0.0, [2.0, 3.0, 0.0, 0.0], u)
    assert d[0] == 0.0 and d[1] < 0.0
    x = [1.0, 0.0, 0.0, 0.0]
    assert off.derivatives(0.0, x, u)[2:] == [1.0, -1.0]
    _, tau, _ = on.law(0.0, x, u)
    frozen = on.derivatives(0.0, x, u)[2:]
    assert abs(tau) > 0.3 and frozen == [0.0, 0.0], (tau, frozen)
    with pytest.raises(ParameterError, match="thrust_min must be >= f_min"):
        PvtolControllerCore(params(anti_windup=1, thrust_min=0.0, f_min=1e-3))
