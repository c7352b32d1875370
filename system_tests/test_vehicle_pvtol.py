"""The planar vehicle (PVTOL, hovercraft) through its FMUs and the master: the claims of
docs/vehicles.md ("## PVTOL and hovercraft"), with bounds derived here.

Scenarios (fltrack/ssp/pvtol.py): the 50 m circle o_r = 50 (cos t, sin t) at 1 rad/s, the
vehicle at rest at (-50, -50) m tilted 135 degrees (theta0 = 3 pi/4) with f(0) = 1.5 g M, the
virtual structure starting at rest at the vehicle; g = 1, M0 = J0 = 1, (s + 5)^5.
"""
import math

import numpy as np
import pytest

from fltrack.controller.core import repeated_pole_coefficients
from fltrack.ssp.pvtol import LIMITED_THRUST, LIMITED_TORQUE
from fltrack.studies.results import Results
from fltrack.testing import cli, linear_response

THETA0 = 0.75 * math.pi
#: y''(0) = R(theta0) e2 f(0)/M0 - g e2 (y(0) = y'(0) = y'''(0) = int y(0) = 0: the virtual
#: structure starts at rest at the vehicle, omega(0) = f'(0) = 0)
YDD0 = (-math.sin(THETA0) * 1.5, math.cos(THETA0) * 1.5 - 1.0)
RADIUS, RATE = 50.0, 1.0


def planar(r, name):
    """(n, 2) array of name[1], name[2]."""
    return np.stack([r[f"{name}[1]"], r[f"{name}[2]"]], axis=1)


def pole_response(pole, t):
    a = repeated_pole_coefficients(pole)
    return np.stack([linear_response(a, [0.0, 0.0, 0.0, YDD0[i], 0.0], t) for i in (0, 1)],
                    axis=1)


#: measured deviation of the co-simulated y from the linear response, divided by h (h = 5
#: and 10 ms agree to 1 %: O(h)), and ||y|| over t >= 30 s divided by h (pole 5)
MEASURED_DEV_OVER_H = {4.0: 0.613, 5.0: 0.457}
MEASURED_FLOOR_OVER_H = 0.0028


@pytest.mark.parametrize("pole", [4.0, 5.0])
@pytest.mark.parametrize("h", [0.01, 0.005])
def test_nominal_output_error_follows_the_pole_dynamics(run_scenario, pole, h):
    """M = M0, J = J0, no disturbance: the law makes y'''' = -a4 y''' - ... - a0 int(y)
    exactly, so each axis of y is the (s + p)^5 response from (0, 0, 0, y''(0), 0).  The
    co-simulation adds O(h) (inputs held over a step): bound 1.2 x the measured constant."""
    _, r = run_scenario("pvtol_nominal", h=h, overrides={"controller.pole": pole})
    t, y = r.time, planar(r, "controller.y")
    lin = pole_response(pole, t)
    tol = 1.2 * MEASURED_DEV_OVER_H[pole] * h
    assert np.abs(y - lin).max() <= tol
    # the response is this pole's: the neighbouring pole's is well outside the tolerance
    assert np.abs(pole_response(pole - 1.0, t) - lin).max() > 3.0 * tol
    # it decays at the pole rate: after 30/p s the linear part is < 1e-3 of its peak ...
    assert np.abs(lin[t >= 30.0 / pole]).max() < 1e-3 * np.abs(lin).max()
    # ... and the co-simulated ||y|| ends on the O(h) floor
    if pole == 5.0:
        ny = np.linalg.norm(y, axis=1)
        assert ny[t >= 30.0].max() <= 1.2 * MEASURED_FLOOR_OVER_H * h


def test_constant_force_disturbance_is_rejected(run_scenario):
    """Delta_chi = (2, 0) alone: the controller's y'' is off by the constant -Delta_chi, its
    y''' not at all (no drag), so the loop's only input is constant and the integrator
    absorbs it: ||y|| back on the O(h) floor (measured 0.0062 h; bound 0.008 h) and int(y)
    settles where a0 int(y) = a3 Delta_chi: 250 * 2 / 3125 = 0.16 m s on e1."""
    h = 0.01
    _, r = run_scenario("pvtol_nominal", h=h, overrides={"plant.dist_accel_world[1]": 2.0},
                        record=["controller.yI[1]", "controller.yI[2]"])
    t = r.time
    assert np.linalg.norm(planar(r, "controller.y"), axis=1)[t >= 30.0].max() <= 0.008 * h
    a = repeated_pole_coefficients(5.0)
    assert r["controller.yI[1]"][-1] == pytest.approx(a[3] * 2.0 / a[0], abs=0.2 * h)
    assert abs(r["controller.yI[2]"][-1]) < 0.1 * h


def test_moment_disturbance_gives_the_predicted_bounded_error(run_scenario):
    """pvtol_disturbed (Delta_chi = (2, 0), Delta_T = 2): the moment is not rejected.  The
    plant's omega' exceeds the law's by Delta_T, which adds -n f Delta_T / M0 to y''''
    (n = R e1, from the term -n omega' f / M0): a vector of length |f| Delta_T / M0 turning
    with the heading, once per lap (omega ~ 1 rad/s).  Through int y = d/(s + p)^5 the steady
    ||y|| is |f| Delta_T / M0 * w / |j w + p|^5 = 2 * 50 / 26^2.5 = 0.0290 m (|f| ~ 50 N);
    measured 0.0290 m.  Bound: the prediction with |f| over its measured range, +-10 %."""
    _, r = run_scenario("pvtol_disturbed", record=["plant.omega"])
    t = r.time
    late = t >= 30.0
    ny = np.linalg.norm(planar(r, "controller.y"), axis=1)[late]
    f = np.abs(r["controller.thrust"][late])
    gain = RATE / abs(1j * RATE + 5.0) ** 5
    assert 0.9 * f.min() * 2.0 * gain <= ny.max() <= 1.1 * f.max() * 2.0 * gain
    assert ny.max() == pytest.approx(0.0290, rel=0.05)


def mass_mismatch_bound(mu, pole, radius=RADIUS, w=RATE):
    """Steady ||y|| under pure mass mismatch mu = M0/M on the planar circle: the linear error
    dynamics of system_tests/test_robustness.py (docs/math.md, "Mass mismatch") with the
    circle's phasor radius (1, -j) e^(j w t): ||y|| = radius |s F/P| at s = j w, constant."""
    a0, a1, a2, a3, a4 = repeated_pole_coefficients(pole)
    s = 1j * w
    P = s ** 5 + a4 * s ** 4 + a3 * s ** 3 + mu * (a2 * s ** 2 + a1 * s + a0)
    return radius * abs(s * (1.0 - mu) * (s ** 4 + a4 * s ** 3 + a3 * s ** 2) / P)


def test_mismatch_is_bounded_and_a_higher_gain_shrinks_the_bound(run_scenario):
    """pvtol_mismatch (M = 2 M0, J = 2 J0, Delta_chi, Delta_T): bounded, not converging
    (Theorem 1).  The pure-mass prediction is the yardstick (3.842 m for p = 5; measured
    3.840 m: the inertia mismatch and Delta_T add little): within 5 % for each pole, and it
    shrinks as p grows (p = 4, 5, 6: 7.62, 3.84, 2.23 m predicted)."""
    bounds = []
    for pole in (4.0, 5.0, 6.0):
        _, r = run_scenario("pvtol_mismatch", overrides={"controller.pole": pole})
        t = r.time
        ny = np.linalg.norm(planar(r, "controller.y"), axis=1)
        last = ny[t >= 30.0].max()
        assert last == pytest.approx(mass_mismatch_bound(0.5, pole), rel=0.05), pole
        assert last <= 1.01 * ny[(t >= 20.0) & (t < 30.0)].max()     # not growing
        bounds.append(last)
    assert mass_mismatch_bound(0.5, 5.0) == pytest.approx(3.842, abs=1e-3)
    assert bounds[0] > bounds[1] > bounds[2] and bounds[0] > 3.0 * bounds[2]


def test_attitude_and_thrust_stay_bounded_over_a_long_run(run_scenario):
    """No zero dynamics are left (8 states, relative degrees 4 + 4), so the attitude is a
    function of the tracking: with f > 0 the thrust vector R e2 f / M = o'' + g e2 - Delta_chi
    (the plant's (4)) fixes theta and f.  With o = p + y, p -> o_r (|o_r''| = |o_r'''| =
    r w^2 = 50) and y bounded by Y (turning at w = 1: |y''| = |y'''| = Y):

        M (50 - |g e2 - Delta_chi| - Y) <= |f| <= M (50 + |g e2 - Delta_chi| + Y),
        |omega| = |A x A'| / |A|^2 <= (50 + Y) / (50 - |g e2 - Delta_chi| - Y),  A = f R e2 / M.

    pvtol_mismatch over 200 s (M = 2, |g e2 - Delta_chi| = sqrt 5, Y = 1.1 x 3.842 m): f in
    [87.8, 112.2] N, |omega| <= 1.23 rad/s from t = 30 s on; and nothing grows over the run."""
    _, r = run_scenario("pvtol_mismatch", stop=200.0, record=["plant.omega", "plant.theta"])
    t = r.time
    late = t >= 30.0
    f, w = r["controller.thrust"], r["plant.omega"]
    Y, d, M = 1.1 * mass_mismatch_bound(0.5, 5.0), math.sqrt(5.0), 2.0
    lo, hi = M * (50.0 - d - Y), M * (50.0 + d + Y)
    assert lo <= f[late].min() and f[late].max() <= hi, (f[late].min(), f[late].max())
    assert np.abs(w[late]).max() <= (50.0 + Y) / (50.0 - d - Y)
    # bounded, not slowly growing: the last 50 s stay within the range of [30, 80] s
    early, last = (t >= 30.0) & (t < 80.0), t >= 150.0
    assert np.abs(w[last]).max() <= 1.01 * np.abs(w[early]).max()
    ny = np.linalg.norm(planar(r, "controller.y"), axis=1)
    assert ny[last].max() <= 1.01 * ny[early].max()
    # theta itself turns once per lap (R(theta) is what is bounded): 170 s of laps
    assert r["plant.theta"][-1] - r["plant.theta"][t >= 30.0][0] == pytest.approx(170.0, rel=0.02)


def test_hovercraft_tracks_the_circle(run_scenario):
    """hovercraft_nominal (g = 0, drag 0.2 1/s known to the law): the linearization is exact
    with drag (docs/vehicles.md), so ||y|| ends on the O(h) floor (measured 7.3e-5 h; bound
    1e-4 h) and the thrust settles at M |o_r'' + c v| = sqrt(50^2 + (0.2 * 50)^2) = 51.0 N."""
    h = 0.01
    _, r = run_scenario("hovercraft_nominal", h=h)
    t = r.time
    late = t >= 30.0
    assert np.linalg.norm(planar(r, "controller.y"), axis=1)[late].max() <= 1e-4 * h
    assert r["controller.thrust"][late] == pytest.approx(math.hypot(50.0, 10.0), rel=1e-3)


def test_zero_thrust_is_a_named_error_with_the_rows_kept(tmp_path):
    """A hovercraft told to hover where it starts: nothing to push against, the thrust must
    reach 0, where the law is singular.  `fltrack run` stops with the named error, exit
    status 1, every whole row kept in results.csv and finite."""
    out = tmp_path / "run"
    rc, text = cli("run", "hovercraft_nominal", "--out", out, "--no-plots", "--quiet",
                   "--set", "exosystem.reference=2",
                   "--set", "exosystem.ref_center[1]=-50", "--set", "exosystem.ref_center[2]=-50")
    assert rc == 1, text
    error = (out / "error.txt").read_text()
    assert "controller" in error and "singular at f = 0" in error and "t = " in error, error
    r = Results(out / "results.csv")
    assert 1 < len(r.time) and r.time[-1] < 40.0
    assert np.all(np.isfinite(r.data))


def figure8_thrust_and_rate(c=0.2, r=RADIUS, w=0.5, n=20000):
    """Over one period of the figure-eight o_r = (r sin wt, r/2 sin 2wt): the hovercraft's
    thrust vector per unit mass A = o_r'' + c o_r' (g = 0, tracking exactly) and its turn
    rate A x A' / |A|^2 with A' = o_r''' + c o_r'': (min |A|, max |A|, max |rate|)."""
    t = np.linspace(0.0, 2 * math.pi / w, n)
    d1 = np.stack([r * w * np.cos(w * t), r * w * np.cos(2 * w * t)], axis=1)
    d2 = np.stack([-r * w ** 2 * np.sin(w * t), -2 * r * w ** 2 * np.sin(2 * w * t)], axis=1)
    d3 = np.stack([-r * w ** 3 * np.cos(w * t), -4 * r * w ** 3 * np.cos(2 * w * t)], axis=1)
    A, Ad = d2 + c * d1, d3 + c * d2
    nA = np.linalg.norm(A, axis=1)
    rate = (A[:, 0] * Ad[:, 1] - A[:, 1] * Ad[:, 0]) / nA ** 2
    return nA.min(), nA.max(), np.abs(rate).max()


def test_hovercraft_flies_the_figure_eight(run_scenario):
    """hovercraft_figure8: exact linearization, so ||y|| ends on the O(h) floor (measured
    0.188 h at h = 10 ms and 0.189 h at 5 ms: larger than on the circle, the heading turns
    up to 7 rad/s; bound 1.2 x); once the exosystem has converged (t >= 40 s) the thrust is
    M |o_r'' + c o_r'| and the turn rate that vector's (figure8_thrust_and_rate): f within
    2 % of [min, max] |A|, |omega| within 5 % of its maximum."""
    h = 0.01
    _, r = run_scenario("hovercraft_figure8", h=h)
    t = r.time
    late = t >= 40.0
    assert np.linalg.norm(planar(r, "controller.y"), axis=1)[late].max() <= 1.2 * 0.189 * h
    lo, hi, rate = figure8_thrust_and_rate()
    f, w = r["controller.thrust"][late], r["plant.omega"][late]
    assert 0.98 * lo <= f.min() and f.max() <= 1.02 * hi, (f.min(), f.max(), lo, hi)
    assert np.abs(w).max() == pytest.approx(rate, rel=0.05)


@pytest.fixture(scope="module")
def limited_runs(run_scenario):
    """pvtol_limited_aw, the same without limits, and pvtol_limited (which stops)."""
    runs = {"aw": run_scenario("pvtol_limited_aw")[1],
            "free": run_scenario("pvtol_limited_aw", overrides={
                "plant.limits": False, "controller.anti_windup": 0})[1]}
    runs["plain"] = run_scenario("pvtol_limited", check=False)
    return runs


def test_with_anti_windup_the_limited_pvtol_recovers(limited_runs):
    """pvtol_limited_aw (pvtol_mismatch's M = 2 M0, J = 2 J0, Delta_chi, Delta_T; thrust in
    [0.2, 39.24] N, |tau| <= 55.49 N m; the circle at 0.1 rad/s starting at the vehicle, the
    flip from 135 degrees): the torque clips in the flip, and once the last clipping ends the
    loop is the unlimited one from the state reached then, whose (s + 5)^5 transient is gone
    long before t = 30 s (the argument of system_tests/test_actuators.py): max ||y|| over [30, 40] s
    within 2 x that of the same run without limits (measured equal, 0.00406 m).  The box
    holds for what acts and for the controller's own thrust state, which never nears the
    singularity f = 0 (thrust_min = 0.2 N >= f_min)."""
    aw, free = limited_runs["aw"], limited_runs["free"]
    t = aw.time
    clipped = ((aw["plant.thrust_applied"] != aw["controller.thrust"])
               | (aw["plant.torque_applied"] != aw["controller.torque"]))
    assert clipped.any() and t[clipped].max() < 10.0
    level = np.linalg.norm(planar(free, "controller.y"), axis=1)[free.time >= 30.0].max()
    ny = np.linalg.norm(planar(aw, "controller.y"), axis=1)
    assert ny[t >= 30.0].max() <= 2.0 * level
    lo, hi = LIMITED_THRUST
    assert (aw["controller.thrust"] >= lo).all() and (aw["controller.thrust"] <= hi).all()
    assert (aw["plant.thrust_applied"] >= lo).all() and (aw["plant.thrust_applied"] <= hi).all()
    assert np.abs(aw["plant.torque_applied"]).max() <= LIMITED_TORQUE


def test_without_anti_windup_the_limited_pvtol_runs_into_the_singularity(limited_runs):
    """pvtol_limited (the same, anti_windup = 0): the law, not told that the torque is
    clipped, winds its thrust chain through 0 within the flip (measured t = 0.14 s): the
    run stops with the named singularity, where the anti-windup run goes on to recover."""
    result, r = limited_runs["plain"]
    assert not result.completed
    assert "singular at f = 0" in str(result.error)
    assert r is not None and r.time[-1] < 1.0
