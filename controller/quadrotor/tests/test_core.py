"""Unit tests of the controller core (eqs. 21-25)."""
import math

import numpy as np
import pytest

from fltrack.contract import ModelError, ParameterError
from fltrack.controller.core import ControllerCore, hurwitz_problem, repeated_pole_coefficients
from fltrack.controller.interface import INTERFACE
from fltrack.geometry import exp_so3
from fltrack.integrators import rk4
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE as PLANT

ASYM0 = {"I0[1,1]": 1.2, "I0[2,2]": 0.9, "I0[3,3]": 2.1, "I0[1,2]": 0.05, "I0[1,3]": -0.1,
         "I0[2,3]": 0.15}


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def random_inputs(rng):
    R = exp_so3(rng.normal(size=3) * 1.5)
    o, v, W = rng.normal(size=3) * 3, rng.normal(size=3), rng.normal(size=3) * 2
    target = [list(rng.normal(size=3)) for _ in range(5)]
    return list(o) + list(R) + list(v) + list(W) + sum(target, [])


def test_repeated_pole_coefficients():
    assert repeated_pole_coefficients(5.0) == (3125.0, 3125.0, 1250.0, 250.0, 25.0)
    a = repeated_pole_coefficients(2.5)
    roots = np.roots([1, a[4], a[3], a[2], a[1], a[0]])
    assert np.allclose(roots, -2.5, atol=1e-2)


def test_hurwitz_check_agrees_with_the_roots():
    rng = np.random.default_rng(1)
    checked = {True: 0, False: 0}
    for _ in range(400):
        a = tuple(rng.uniform(-5, 60, size=5))
        stable = bool(np.all(np.roots([1, a[4], a[3], a[2], a[1], a[0]]).real < -1e-9))
        if abs(np.roots([1, a[4], a[3], a[2], a[1], a[0]]).real.max()) < 1e-6:
            continue  # marginal: skip
        assert (hurwitz_problem(a) is None) == stable, a
        checked[stable] += 1
    assert checked[True] > 20 and checked[False] > 20


def test_law_linearizes_the_nominal_plant_exactly():
    """Apply the law's (f'', tau) to the nominal plant and recompute y'''' independently
    (numpy, from the plant's own Omega'): it must equal -a4 y''' - ... - a0 int(y)."""
    rng = np.random.default_rng(7)
    g = 9.81
    ctrl = ControllerCore(params(M0=1.7, g=g, k_Omega=3.0, pole=2.0, **ASYM0))
    plant = PlantCore({**{n: PLANT.var(n).start for n in PLANT.parameters}, "M": 1.7, "g": g,
                       **{k.replace("I0", "I"): v for k, v in ASYM0.items()}})
    a0, a1, a2, a3, a4 = ctrl.a
    for _ in range(50):
        u = random_inputs(rng)
        x = [float(rng.uniform(2, 30)), float(rng.normal() * 5)] + list(rng.normal(size=3))
        fdd, t1, t2, t3, y = ctrl.law(0.0, x, u)
        R = np.array(u[3:12]).reshape(3, 3)
        W = np.array(u[15:18])
        xp = list(R.ravel()) + u[0:3] + list(R.T @ np.array(u[12:15])) + list(W)
        Wd = np.array(plant.derivatives(0.0, xp, [x[0], t1, t2, t3, 0, 0, 0, 0, 0, 0])[15:18])
        f, fd, M0 = x[0], x[1], 1.7
        e3 = np.array([0, 0, 1.0])
        p = [np.array(u[18 + 3 * k: 21 + 3 * k]) for k in range(5)]
        yv = np.array(u[0:3]) - p[0]
        yd = np.array(u[12:15]) - p[1]
        ydd = R @ e3 * f / M0 - g * e3 - p[2]
        yddd = R @ (np.cross(W, e3) * f + e3 * fd) / M0 - p[3]
        ydddd = R @ (np.cross(W, np.cross(W, e3)) * f + 2 * np.cross(W, e3) * fd + e3 * fdd
                     - np.cross(e3, Wd) * f) / M0 - p[4]
        v = -a4 * yddd - a3 * ydd - a2 * yd - a1 * yv - a0 * np.array(x[2:5])
        assert np.allclose(ydddd, v, atol=1e-9 * (1 + np.abs(v).max()))
        assert t3 == pytest.approx(-3.0 * W[2])
        assert np.allclose(y, yv)


def test_output_derivatives_match_finite_differences_of_a_closed_loop_run(root):
    """y', y'', y''' of the law (nominal model) against finite differences of y along a
    plant run (the monolithic nominal loop, where the nominal model is exact)."""
    from fltrack.master.monolithic import CoupledCores
    from fltrack.studies.scenario import load_scenario
    from scipy.integrate import solve_ivp
    sc = load_scenario("case_i")
    cc = CoupledCores(sc.system, sc.parameter_sets())
    sol = solve_ivp(cc.rhs, (0, 3.0), cc.x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    ic = cc.order.index("controller")
    ctrl = cc.cores[ic]
    dt = 1e-3
    for t in (0.2, 0.8, 1.5, 2.5):
        ts = t + dt * np.arange(-3, 4)
        ys = []
        for s in ts:
            xs, us, _ = cc.evaluate(s, sol.sol(s))
            ys.append(ctrl.output_derivatives(s, xs[ic], us[ic])[0])
        ys = np.array(ys)
        xs, us, _ = cc.evaluate(t, sol.sol(t))
        y, yd, ydd, yddd = (np.array(v) for v in ctrl.output_derivatives(t, xs[ic], us[ic]))
        fd1 = (ys[4] - ys[2]) / (2 * dt)
        fd2 = (ys[4] - 2 * ys[3] + ys[2]) / dt ** 2
        fd3 = (ys[5] - 2 * ys[4] + 2 * ys[2] - ys[1]) / (2 * dt ** 3)
        assert np.allclose(fd1, yd, atol=1e-6)
        assert np.allclose(fd2, ydd, atol=1e-4)
        assert np.allclose(fd3, yddd, atol=2e-3)


def test_specialized_rk4_equals_generic_rk4():
    rng = np.random.default_rng(3)
    ctrl = ControllerCore(params())
    u = random_inputs(rng)
    x = [4.0, 0.5, 0.1, -0.2, 0.3]
    mine = ctrl.step(0.0, 0.01, x, u)
    generic = rk4(lambda s, z: ctrl.derivatives(s, z, u), 0.0, x, 0.01)
    assert np.abs(np.array(mine) - np.array(generic)).max() < 1e-12


def test_singular_thrust_is_a_named_error_with_time_and_value():
    ctrl = ControllerCore(params(f_min=0.01))
    u = random_inputs(np.random.default_rng(0))
    with pytest.raises(ModelError) as e:
        ctrl.law(1.25, [0.004, 0.0, 0.0, 0.0, 0.0], u)
    msg = str(e.value)
    assert "0.004" in msg and "f_min = 0.01" in msg and "t = 1.25" in msg
    with pytest.raises(ModelError, match="not finite"):
        ctrl.law(0.0, [math.nan, 0.0, 0.0, 0.0, 0.0], u)


@pytest.mark.parametrize("over, name", [
    ({"M0": 0.0}, "M0"), ({"I0[1,1]": -1.0}, "I0"), ({"pole": 0.0}, "pole"),
    ({"pole": -5.0}, "pole"), ({"k_Omega": 0.0}, "k_Omega"), ({"f_min": 0.0}, "f_min"),
    ({"f0": 1e-4}, "f0"), ({"g": math.nan}, "g"),
    ({"use_coefficients": True, "a0": -1.0}, "a0..a4"),
    ({"use_coefficients": True, "a3": 1.0, "a2": 1000.0}, "a0..a4"),
])
def test_bad_parameters_name_the_parameter(over, name):
    with pytest.raises(ParameterError) as e:
        ControllerCore(params(**over))
    assert e.value.name == name


def test_explicit_hurwitz_coefficients_are_used():
    a = repeated_pole_coefficients(3.0)
    ctrl = ControllerCore(params(use_coefficients=True, **{f"a{k}": a[k] for k in range(5)}))
    assert ctrl.a == a


def test_a_thrust_sign_change_within_a_step_is_the_singularity():
    """|f| may jump across f_min between samples: a sign change in a step is reported too."""
    ctrl = ControllerCore(params(f_min=1e-6))
    u = random_inputs(np.random.default_rng(2))
    with pytest.raises(ModelError, match="crossed zero"):
        ctrl.step(0.0, 0.1, [0.05, -20.0, 0.0, 0.0, 0.0], u)


#: a start where the first RK4 substep's stages overshoot f = 0 but its end does not
#: (default inputs: hover at the origin, f'' ~ +M0 a3 g pulls f back up; found by a scan)
OVERSHOOT = {"f0": 1e-3, "f0_rate": -0.3, "f_min": 1e-9}


def test_a_stage_overshoot_is_halved_away_not_reported():
    """Stages 2-4 of the full substep cross zero while its end keeps the sign: that is the
    integrator's extrapolation, not the state.  The step halves the substep (at most
    STAGE_HALVINGS times) and passes; the result is the two half substeps' RK4."""
    from fltrack.controller import core as core_mod
    ctrl = ControllerCore(params(**OVERSHOOT))
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    x0 = ctrl.initial_state()
    x1, stages = ctrl._rk4(0.0, 0.01, x0, u)
    assert x1[0] > 0.0 and min(stages) <= 0.0          # the situation the check misread
    assert core_mod.stage_overshoot(x0[0], x1[0], *stages)
    x = ctrl.step(0.0, 0.01, x0, u)
    assert x[0] > 0.0
    xs = x0   # the halvings, by hand: each half again checked
    for k in range(2):
        xs = ctrl._substep_halving(0.0, x0[0], 0.005 * k, 0.005, xs, u, 1)
    assert x == xs


def test_a_stage_overshoot_that_survives_the_halvings_says_so(monkeypatch):
    """With no halving allowed the same start fails, and the message says it was a stage,
    not the thrust, that crossed zero."""
    from fltrack.controller import core as core_mod
    monkeypatch.setattr(core_mod, "STAGE_HALVINGS", 0)
    ctrl = ControllerCore(params(**OVERSHOOT))
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    with pytest.raises(ModelError, match="an RK4 stage of the thrust crossed zero") as e:
        ctrl.step(0.0, 0.01, ctrl.initial_state(), u)
    assert "crossed zero (from" not in str(e.value)


def test_a_real_crossing_is_not_retried():
    """The end of a substep changing sign is the thrust itself through zero: the crossing
    message at once (the same start as above, pushed down harder)."""
    ctrl = ControllerCore(params(**dict(OVERSHOOT, f0_rate=-1.5)))
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    with pytest.raises(ModelError, match=r"thrust f crossed zero \(from 0.001 N"):
        ctrl.step(0.0, 0.01, ctrl.initial_state(), u)
