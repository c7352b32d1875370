"""The fully actuated rigid body's loop through the FMUs and the master (docs/vehicles.md,
"Fully actuated rigid body"; scenarios rigidbody_*, values in fltrack/ssp/rigidbody.py).

Derivations of the bounds:

* Nominal (M = M0, B = B0, d = d0, no disturbance): the force makes y'' = -a2 y' - a1 y
  - a0 int(y) exactly, so y is the response of (s + p)^3 from y(0) = (1, -1, 0.5) m,
  y'(0) = 0, int(y)(0) = 0, whatever the attitude does.  The co-simulation adds an O(h)
  error (the force is computed with R and the target at the step's start and held while the
  body turns, the target accelerates); its constant was measured at h = 10 and 5 ms (the
  same to 3 digits: first order): max |y - y_lin| = 0.648 h for p = 2, 0.940 h for p = 3;
  ||y|| for t >= 30 s (the helix at steady state) = 1.3e-3 h for p = 2.  The bounds are those
  constants times 1.2.
* Disturbed: a constant Delta_chi adds Delta_chi to y'' = ...: the integral absorbs it,
  int(y) -> Delta_chi / a0 and y -> 0 (to the same O(h) floor).  The moment Delta_T: the
  attitude loop's equilibrium has Omega = 0 and k_R e_R = I Delta_T, so e_R -> I Delta_T / k_R
  = (0.05, 0.05, 0.1) (it exists since |I Delta_T| < k_R; |e_R| <= 1).
* Mismatch (M = c M0, I = c I0, d = c d0, c = 2, buoyancy unchanged, the current): with the
  attitude at R_d = I (it converges: no moment disturbance; the PD law needs no inertia),
  per horizontal axis c yI''' + (a2 + (c - 1) delta) yI'' + a1 yI' + a0 yI = -(c - 1)(p2 +
  delta p1) + const, delta = d0 / M0: the constants (weight, current, the vertical drag of
  the constant descent) are absorbed by the integral, and on the helix (radius r, rate w) the
  steady error is the circle of radius
      |Y| = (c - 1) r w^2 |jw + delta| / |c (jw)^3 + (a2 + (c - 1) delta)(jw)^2 + a1 jw + a0|,
  0.013299 m for p = 2 and 0.0016771 m for p = 4 (roughly (c - 1) r w^2 |jw + delta| / p^3:
  a higher gain gives a smaller bound).  Asserted to 1 %, after 58 s of transient.
* Zero dynamics: with W = k_R Psi + Omega . I Omega / 2, dW/dt = -k_Omega |Omega|^2 for any I
  (docs/vehicles.md), so Psi(t) <= W(0) / k_R = Psi(0) (at rest initially) and
  |Omega|^2 <= 2 k_R Psi(0) / lambda_min(I) for all t; LaSalle gives Psi -> 0 from any start
  off the measure-zero set that tends to the 180-degree equilibria.
"""
import json

import numpy as np
import pytest

from fltrack.cli import main
from fltrack.rigidbody_controller.core import repeated_pole_coefficients
from fltrack.studies.results import Results
from fltrack.testing import companion

Y0 = np.array([1.0, -1.0, 0.5])
MEASURED_DEV_OVER_H = {2.0: 0.648, 3.0: 0.940}
FLOOR_OVER_H = 1.3e-3
ATT = ["controller.attitude_psi"] + [f"controller.attitude_error[{i}]" for i in (1, 2, 3)]
YI = [f"controller.yI[{i}]" for i in (1, 2, 3)]


def _linear(pole, t):
    """y(t) of the (s + p)^3 error dynamics from (yI, y, y')(0) = (0, Y0, 0), each axis, at
    the equally spaced times t: one matrix exponential, propagated (fltrack.testing's
    linear_response makes one per time, 8 s for these 4000 rows and 3 axes)."""
    from scipy.linalg import expm
    E = expm(companion(repeated_pole_coefficients(pole)) * (t[1] - t[0]))
    assert np.allclose(np.diff(t), t[1] - t[0])
    x = np.stack([np.zeros(3), Y0, np.zeros(3)])       # rows yI, y, y'; a column per axis
    out = np.empty((len(t), 3))
    for k in range(len(t)):
        out[k] = x[1]
        x = E @ x
    return out


def _vec(r, names):
    return np.stack([r[n] for n in names], axis=1)


@pytest.mark.parametrize("pole, h", [(2.0, 0.01), (2.0, 0.005), (3.0, 0.01)])
def test_nominal_error_follows_the_pole_dynamics(run_scenario, pole, h):
    _, r = run_scenario("rigidbody_nominal", h=h, stop=40.0, overrides={"controller.pole": pole})
    t = r.time
    y = r.vector("controller.y")
    lin = _linear(pole, t)
    tol = 1.2 * MEASURED_DEV_OVER_H[pole] * h
    dev = np.abs(y - lin).max()
    assert dev <= tol, dev
    # the pole's response and no other: the neighbouring pole's is far outside tol
    other = _linear(pole + 0.5, t)
    assert np.abs(other - lin).max() > 10.0 * tol
    ny = np.linalg.norm(y, axis=1)
    assert ny[0] == pytest.approx(1.5)
    if pole == 2.0:   # the O(h) floor on the helix
        assert ny[t >= 30.0].max() <= 1.2 * FLOOR_OVER_H * h, ny[t >= 30.0].max()


def test_constant_current_and_moment_are_rejected(run_scenario):
    _, r = run_scenario("rigidbody_disturbed", record=ATT + YI)
    t = r.time
    ny = np.linalg.norm(r.vector("controller.y"), axis=1)
    assert ny[t >= 40.0].max() <= 1.2 * FLOOR_OVER_H * 0.01, ny[t >= 40.0].max()
    a0 = repeated_pole_coefficients(2.0)[0]
    assert np.abs(_vec(r, YI)[-1] - np.array([0.3, -0.2, 0.1]) / a0).max() < 1e-4
    eR = _vec(r, ATT[1:])
    assert np.abs(eR[t >= 40.0] - np.array([0.2, 0.2, 0.4]) / 4.0).max() < 1e-6


def _steady_radius(c, pole, r=5.0, w=0.2, delta=0.5):
    a0, a1, a2 = repeated_pole_coefficients(pole)
    s = 1j * w
    return abs((c - 1) * s * (s + delta) * r * w
               / (c * s ** 3 + (a2 + (c - 1) * delta) * s ** 2 + a1 * s + a0))


def test_mismatch_bound_and_higher_gain(run_scenario):
    bounds = {}
    for pole in (2.0, 4.0):
        _, r = run_scenario("rigidbody_mismatch", stop=90.0, overrides={"controller.pole": pole})
        t = r.time
        ny = np.linalg.norm(r.vector("controller.y"), axis=1)
        late = ny[t >= 58.0]
        predicted = _steady_radius(2.0, pole)
        assert late.max() == pytest.approx(predicted, rel=0.01), (pole, late.max(), predicted)
        assert late.min() == pytest.approx(predicted, rel=0.01)
        bounds[pole] = late.max()
    assert bounds[4.0] < bounds[2.0] / 7.0


def test_attitude_zero_dynamics_converge_and_stay_bounded_over_a_long_run(run_scenario):
    """300 s of the nominal loop (h = 10 ms): Psi never exceeds Psi(0) = 1 - cos 150 deg
    (1e-3 of slack for the held torque), |Omega| stays under sqrt(2 k_R Psi(0) / 1) (slack
    1 %), Psi < 1e-6 after 15 s and stays there; R stays on SO(3)."""
    _, r = run_scenario("rigidbody_nominal", stop=300.0, record=ATT)
    t = r.time
    psi = r["controller.attitude_psi"]
    psi0 = 1.0 - np.cos(np.radians(150.0))
    assert psi[0] == pytest.approx(psi0, abs=1e-9)
    assert psi.max() <= psi0 + 1e-3
    W = np.linalg.norm(r.vector("plant.Omega_body"), axis=1)
    assert W.max() <= 1.01 * np.sqrt(2.0 * 4.0 * psi0)
    assert np.abs(psi[t >= 15.0]).max() < 1e-6
    assert r["plant.orthonormality_error"].max() < 1e-12


def test_general_tracking_problem(run_scenario):
    """The turning virtual structure with the moving target point: the point has the
    derivatives the controller needs (p, p', p''), so y -> 0 as in the nominal case."""
    _, r = run_scenario("rigidbody_general")
    t = r.time
    ny = np.linalg.norm(r.vector("controller.y"), axis=1)
    assert ny[t >= 30.0].max() < 1e-4, ny[t >= 30.0].max()


@pytest.mark.parametrize("setting, words", [
    ("plant.I[3,3]=0", ["plant", "parameter 'I'", "not positive definite"]),
    ("controller.k_R=-1", ["controller", "parameter 'k_R'", "must be > 0"]),
])
def test_bad_parameter_is_named_and_the_run_fails(fmus, tmp_path, setting, words):
    """A singular inertia (or a bad gain) stops the run before the first step with a message
    naming the component and the parameter; exit status non-zero, no traceback."""
    code = main(["run", "rigidbody_nominal", "--set", setting, "--out", str(tmp_path),
                 "--quiet", "--no-plots"])
    assert code != 0
    text = (tmp_path / "error.txt").read_text()
    assert all(w in text for w in words), text
    assert "Traceback" not in text
    info = json.loads((tmp_path / "summary.json").read_text())
    assert not info.get("completed")
    if (tmp_path / "results.csv").exists():
        Results(tmp_path / "results.csv")   # whatever rows it has are whole


def _recovery(r, start):
    t = r.time
    y = r.vector("controller.y")
    ny = np.linalg.norm(y, axis=1)
    outside = np.nonzero(ny > 0.01 * start)[0]
    return -y[:, 0].min(), t[outside[-1]]


def test_saturation_with_and_without_anti_windup(run_scenario):
    """Force box +-3 N per body axis (a_max = 3 m/s^2 for M = 1 kg), the vehicle 11 m from the
    target along e1 at rest.  No controller can bring it to rest there in less than the
    minimum-time (bang-bang) transfer 2 sqrt(D / a_max) = 3.83 s; with anti-windup the loop
    leaves saturation near that and then settles as the linear (s + 2)^3 loop does from a
    smaller error, (1 + p t + (p t)^2 / 2) e^(-p t) < 1 % after p t = 8.4, 4.2 s: recovery
    (||y|| < 1 % of 11 m for good) within 3.83 + 4.2 = 8.0 s (an engineering bound, not a
    proof: drag lowers the acceleration, the linear phase starts from the state left then;
    measured 5.90 s).  Without anti-windup the integral winds up while the force is clipped:
    measured overshoot 9.8 m (0.031 m with anti-windup) and recovery 42.9 s.  Asserted: the
    bound with anti-windup, and an overshoot over 10 times and a recovery over 3 times larger
    without it."""
    D = 11.0
    _, off = run_scenario("rigidbody_saturated")
    _, on = run_scenario("rigidbody_saturated_aw")
    applied = np.stack([on[f"plant.force_applied_body[{i}]"] for i in (1, 2, 3)], axis=1)
    assert np.abs(applied).max() == pytest.approx(3.0)            # the limits act
    over_on, rec_on = _recovery(on, D)
    over_off, rec_off = _recovery(off, D)
    assert 2.0 * np.sqrt(D / 3.0) <= rec_on <= 2.0 * np.sqrt(D / 3.0) + 4.2, rec_on
    assert over_off > 10.0 * max(over_on, 0.01) and rec_off > 3.0 * rec_on, (over_off, over_on,
                                                                             rec_off, rec_on)
