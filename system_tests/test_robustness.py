"""Disturbances and model mismatch: integral action, the exact linear error dynamics under
pure mass mismatch, Theorem 1's shrinking bound, case (iii).

Pure mass mismatch (docs/math.md, "Mass mismatch"): with mu = M0/M, I = I0, Delta_T = 0 and a
constant Delta_chi the output error obeys the linear, time-invariant

    y'''' + a4 y''' + a3 y'' + mu (a2 y' + a1 y + a0 int y)
        = -(1 - mu) (gamma''' + a4 gamma'' + a3 gamma' + a3 g e3) + a3 Delta_chi,

driven by the exosystem's output gamma (which does not depend on the vehicle).  Once the
exosystem has converged gamma = do_r/dt, so for the reference (27) the steady state is the
frequency response at w = 1 rad/s, computed here independently of the co-simulation.
"""
import math

import numpy as np
import pytest

from fltrack.controller.core import repeated_pole_coefficients
from fltrack.studies.sweep.theory import mass_mismatch_steady_state


MASS_ONLY = {"plant.M": 2.0, "controller.f0": 3.0}


@pytest.mark.parametrize("h", [0.01, 0.005])
def test_constant_wind_is_rejected_by_the_integral_action(run_case, h):
    """Delta_chi alone: steady ||y|| is O(h) (measured 0.11 h) and int(y) settles where
    a0 int(y) = a3 Delta_chi, i.e. 250 * 2 / 3125 = 0.16 m s on the x axis."""
    _, r = run_case("case_i", h=h, overrides={"plant.dist_accel_world[1]": 2.0},
                    record=["controller.yI[1]", "controller.yI[2]", "controller.yI[3]"])
    t = r.time
    ny = np.linalg.norm(r.vector("controller.y"), axis=1)
    assert ny[t >= 30.0].max() <= 0.14 * h
    yI = r.vector("controller.yI")[-1]
    a = repeated_pole_coefficients(5.0)
    assert yI[0] == pytest.approx(a[3] * 2.0 / a[0], abs=0.2 * h)
    assert abs(yI[1]) < 0.1 * h and abs(yI[2]) < 0.1 * h


@pytest.mark.parametrize("wind", [0.0, 2.0])
def test_pure_mass_mismatch_matches_the_linear_prediction(run_case, wind):
    """M = 2 M0: ||y|| settles at the predicted 5.43 m; the co-simulated y agrees with the
    prediction pointwise over the last 10 s to 3 h (measured 2.0 h at h = 5 and 10 ms)."""
    h = 0.01
    _, r = run_case("case_i", h=h, overrides={**MASS_ONLY, "plant.dist_accel_world[1]": wind})
    t = r.time
    tail = t >= 30.0
    y = r.vector("controller.y")[tail]
    pred = mass_mismatch_steady_state(t[tail], 0.5, repeated_pole_coefficients(5.0))
    assert np.linalg.norm(pred, axis=1).max() == pytest.approx(5.4334, abs=1e-3)
    assert np.linalg.norm(y - pred, axis=1).max() <= 3.0 * h


def test_case_iii_is_bounded(run_case):
    """M = 2 M0, I = 2 I0, Delta_chi, Delta_T: bounded, not converging (Theorem 1).  The
    ultimate bound is within 5 % of the pure-mass prediction (the inertia mismatch and
    Delta_T add little: 5.55 m measured against 5.43 m predicted) and does not grow."""
    _, r = run_case("case_iii")
    t = r.time
    ny = np.linalg.norm(r.vector("controller.y"), axis=1)
    last = ny[t >= 30.0].max()
    before = ny[(t >= 20.0) & (t < 30.0)].max()
    assert last <= 1.02 * before
    assert last == pytest.approx(5.4334, rel=0.05)
    assert ny.max() < 6.0


def test_higher_gains_shrink_the_ultimate_bound(run_case):
    """Theorem 1: under the same uncertainty (case iii) raising p shrinks the bound.
    The pure-mass prediction for each p is the yardstick: measured within 10 % of it."""
    bounds = []
    for p in (4.0, 5.0, 6.0):
        _, r = run_case("case_iii", overrides={"controller.pole": p})
        t = r.time
        last = np.linalg.norm(r.vector("controller.y"), axis=1)[t >= 30.0].max()
        pred = np.linalg.norm(mass_mismatch_steady_state(np.linspace(0, 2 * math.pi, 400), 0.5,
                                                         repeated_pole_coefficients(p)), axis=1).max()
        assert last == pytest.approx(pred, rel=0.10), (p, last, pred)
        bounds.append(last)
    assert bounds[0] > bounds[1] > bounds[2]
    assert bounds[0] > 3.0 * bounds[2]


def test_disturbed_nominal_case_ii(run_case):
    """Case (ii): M = M0, I = I0 with Delta_chi and Delta_T.  Delta_T enters through the
    attitude, not as a constant in y'''', so integral action cannot cancel it: bounded small
    error (measured 0.0586 m over the last 10 s at h = 10 ms; O(h) would be ~1e-3 m)."""
    _, r = run_case("case_ii")
    t = r.time
    ny = np.linalg.norm(r.vector("controller.y"), axis=1)
    assert 0.01 < ny[t >= 30.0].max() < 0.08
