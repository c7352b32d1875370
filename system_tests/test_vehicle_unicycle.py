"""The unicycle (differential-drive robot, no-slip) loop through its FMUs and the master.

The law (controller/unicycle/core.py, docs/vehicles.md "## Unicycle") makes
y''' = -a3 y'' - a2 y' - a1 y - a0 int(y) dt for the nominal model, (s + p)^4, p = 2 1/s.
Scenarios: scenarios/unicycle_*.toml (fltrack/ssp/unicycle.py): a circle of radius r = 2 m
at w = 0.5 rad/s (speed r w = 1 m/s), the robot 0.3 m outside it, heading along it at the
reference speed; so y(0) = (0.3, 0) m, y'(0) = 0, y''(0) = -p2(0) = (r w^2, 0) = (0.5, 0)
m/s^2, int(y)(0) = 0.
"""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from fltrack.testing import cli
from fltrack.unicycle_controller.core import repeated_pole_coefficients

R, W, P = 2.0, 0.5, 2.0
#: max |y - y_lin| / h, measured at h = 10 and 5 ms (0.2281 and 0.2279): the bound is 1.2 x
GAP_OVER_H = 0.228
#: (int y, y, y', y'') at t = 0, per axis
INIT = np.array([[0.0, 0.3, 0.0, 0.5], [0.0, 0.0, 0.0, 0.0]])
D, A = np.array([0.3, 0.2]), 0.2   # the disturbed case (fltrack/ssp/unicycle.py)
RECORD = ["plant.theta", "plant.v_forward", "plant.Omega", "plant.constraint_force",
          "exosystem.target_vel[1]", "exosystem.target_vel[2]",
          "exosystem.target_acc[1]", "exosystem.target_acc[2]"]


def vec2(r, name):
    return np.stack([r[f"{name}[1]"], r[f"{name}[2]"]], axis=1)


def linear_y(pole, t):
    """y(t) of (s + p)^4 acting on int(y) from INIT (both axes), t uniformly spaced from 0."""
    a0, a1, a2, a3 = repeated_pole_coefficients(pole)
    Am = np.zeros((4, 4))
    Am[:3, 1:] = np.eye(3)
    Am[3] = [-a0, -a1, -a2, -a3]
    t = np.asarray(t)
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    assert t[0] == 0.0 and np.allclose(np.diff(t), dt)
    step, z, out = expm(Am * dt), INIT.T.copy(), []
    for _ in t:
        out.append(z[1].copy())
        z = step @ z
    return np.array(out)


def gain(pole, s):
    """|s| / |s + p|^4 at s = i*s: the closed loop's response of y to a term in y''' (its
    integral action puts the zero at s = 0)."""
    return abs(s) / abs(1j * s + pole) ** 4


def disturbance_bound(pole, d=D, a=A, v=R * W, w=W):
    """Steady-state amplitude bound of ||y|| under the constant disturbances (linearized about
    the circle, theta = w t + pi/2).  The no-slip constraint takes the lateral part of
    Delta_chi: the plant's y'' differs from the law's model by delta = (Delta_chi . e1) e1,
    and its v' (in the model's y''') by Delta_chi . e1; so
    y''' + a3 y'' + a2 y' + a1 y + a0 int(y) = delta' + a3 delta + (Delta_chi . e1) Omega e2
    + v Delta_T e2.  delta = e1 e1^T Delta_chi = Delta_chi / 2 + a part of amplitude
    |Delta_chi| / 2 at 2 w; (Delta_chi . e1) e2 = J Delta_chi / 2 + amplitude |Delta_chi| / 2
    at 2 w; v Delta_T e2 turns at w.  The constant parts are rejected (the integral's zero at
    s = 0); the rest passes with gain(p, s) per unit of y''' forcing:
    ||y|| <= |d|/2 (|2 i w + a3| + w) gain(p, 2 w) + v a gain(p, w)."""
    a3 = 4.0 * pole
    nd = float(np.linalg.norm(d))
    return (nd / 2 * (abs(2j * w + a3) + w) * gain(pole, 2 * w)
            + v * a * gain(pole, w))


def test_nominal_error_decays_at_the_pole_rate_to_the_co_simulation_level(run_scenario):
    """Nominal: y follows the (s + p)^4 response from INIT; the gap is the O(h) error of
    holding the commands over a step (measured at h = 10 and 5 ms: GAP_OVER_H below, bound
    1.2 times it; halving h halves it).  On the steady circle F = 0 and tau = 0 are constant,
    so holding them costs nothing: ||y|| reaches 1e-9 m within 20 s."""
    gaps = {}
    for h in (0.01, 0.005):
        _, r = run_scenario("unicycle_nominal", h=h, stop=30.0)
        t = r.time
        y = vec2(r, "controller.y")
        keep = slice(None, None, int(round(0.1 / h)))
        gaps[h] = float(np.abs(y[keep] - linear_y(P, t[keep])).max())
        assert np.linalg.norm(y, axis=1)[t >= 20.0].max() < 1e-9
    for h, gap in gaps.items():
        assert gap <= 1.2 * GAP_OVER_H * h, (h, gap)
    assert 1.6 < gaps[0.01] / gaps[0.005] < 2.4
    # the response is this pole's: the neighbouring pole's differs by far more than the gap
    tt = np.linspace(0.0, 10.0, 101)
    assert np.abs(linear_y(P + 0.5, tt) - linear_y(P, tt)).max() > 10 * gaps[0.01]




def test_model_exchange_loop_is_the_linear_response_exactly(tmp_path):
    """The FMI 3.0 ME FMUs integrated as one ODE (fltrack run --model-exchange: DOP853,
    rtol = atol = 1e-10): no held commands, so y is the (s + p)^4 response to the solver's
    tolerance (measured 3.1e-11 m over 40 s; asserted 1e-8), an end-to-end check of the
    derivation through the FMUs."""
    from fltrack.studies.results import Results
    out = tmp_path / "me"
    rc, text = cli("run", "unicycle_nominal", "--model-exchange", "--out", out, "--no-plots",
                   "--quiet", timeout=300)
    assert rc == 0, text
    r = Results(out / "results.csv")
    assert np.abs(vec2(r, "controller.y") - linear_y(P, r.time)).max() < 1e-8

def late_window(r, periods=2):
    """The rows of the last `periods` periods 2 pi / w of the run (the steady state)."""
    return r.time >= r.time[-1] - periods * 2 * math.pi / W


@pytest.mark.parametrize("pole", [2.0, 4.0])
def test_constant_disturbance_rejected_up_to_its_turning_part(run_scenario, pole):
    """Constant unknown force and yaw moment: the integral rejects what is constant in the
    world (the mean of y over whole periods is ~0, below 2 % of the residual), and what the
    constraint turns with the robot stays below disturbance_bound (derived in its docstring:
    0.0673 m at p = 2, 0.0107 m at p = 4; measured 0.0627 and 0.0103: the triangle
    inequality's bound, 7.3 % and 3.6 % above)."""
    _, r = run_scenario("unicycle_disturbed", overrides={"controller.pole": pole})
    y = vec2(r, "controller.y")
    late = late_window(r)
    amp = np.linalg.norm(y[late], axis=1).max()
    assert amp <= disturbance_bound(pole), (amp, disturbance_bound(pole))
    assert amp >= 0.5 * disturbance_bound(pole)   # within 2x of the bound: the analysis holds
    mean = np.linalg.norm(y[late][:-1].mean(axis=0))
    assert mean < 0.02 * amp, (mean, amp)


#: the mismatch case (M = 2 M0, J = 2 J0 and the disturbances): the steady-state amplitude of
#: ||y|| measured (0.1334 m at p = 2, 0.0208 m at p = 4) and the bound stated (+10 %)
MISMATCH_BOUND = {2.0: 0.147, 4.0: 0.023}


def test_mismatch_bounded_and_a_higher_gain_shrinks_the_bound(run_scenario):
    """Mass and inertia twice the nominal with the disturbances: the error stays bounded
    (MISMATCH_BOUND, stated) and the higher pole shrinks it by about the ratio of the nominal
    loop's two disturbance_bound values (6.3 for p = 2 -> 4; a ratio of bounds) within 25 %: the mismatch scales the disturbance's
    effect, the loop's filter sets how much of it passes.  Without disturbances the mismatch
    alone leaves no error on the steady circle (F = 0 and tau = 0 there: the nominal values
    multiply zero)."""
    amps = {}
    for pole in (2.0, 4.0):
        _, r = run_scenario("unicycle_mismatch", overrides={"controller.pole": pole})
        y = vec2(r, "controller.y")
        amps[pole] = np.linalg.norm(y[late_window(r)], axis=1).max()
        assert amps[pole] <= MISMATCH_BOUND[pole], (pole, amps[pole])
        assert np.all(np.isfinite(y))
    bounds = disturbance_bound(2.0) / disturbance_bound(4.0)
    assert 0.75 * bounds < amps[2.0] / amps[4.0] < 1.25 * bounds, (amps, bounds)
    _, r = run_scenario("unicycle_mismatch", overrides={"plant.dist_accel_world[1]": 0.0,
                                                        "plant.dist_accel_world[2]": 0.0,
                                                        "plant.dist_angaccel": 0.0})
    assert np.linalg.norm(vec2(r, "controller.y")[r.time >= 30.0], axis=1).max() < 1e-4


def test_heading_rate_stays_bounded_over_a_long_figure_eight(run_scenario):
    """Zero dynamics.  Plant (5 states) plus the extension F is 6 states, the relative
    degrees are 3 + 3: nothing is left unobserved by y, but on y = y' = y'' = 0 the heading
    and its rate are fixed by the reference: v e1 = p1 gives v = |p1|, theta = arg p1, and
    y'' = 0 gives Omega_ref = (p1 x p2) / |p1|^2, bounded by max|p2| / min|p1| (the
    reference's speed and curvature: |Omega_ref| = speed x curvature).  Over 300 s (24 laps of
    the figure-eight) the robot's Omega converges to Omega_ref computed from the exosystem's
    outputs, within 0.01 rad/s after 20 s (measured 0.0017, the O(h) level), so |Omega| stays
    below that bound plus 0.01; the speed stays above the reference's minimum 0.66 m/s less
    the transient (above 0.5 m/s, far from v_min)."""
    _, r = run_scenario("unicycle_figure8", stop=300.0, record=RECORD)
    t = r.time
    p1, p2 = vec2(r, "exosystem.target_vel"), vec2(r, "exosystem.target_acc")
    speed = np.linalg.norm(p1, axis=1)
    W_ref = (p1[:, 0] * p2[:, 1] - p1[:, 1] * p2[:, 0]) / speed ** 2
    bound = np.linalg.norm(p2, axis=1).max() / speed.min()
    Om = r["plant.Omega"]
    late = t >= 20.0
    assert np.abs(Om - W_ref)[late].max() < 0.01
    assert np.abs(Om[late]).max() <= bound + 0.01
    assert bound < 3.5 * W                      # r w^2 sqrt(4.5) / (r w sqrt(7/16)) = 3.2 w
    # the heading is the reference's direction (mod 2 pi), the speed its speed
    th = r["plant.theta"]
    dth = np.angle(np.exp(1j * (th - np.arctan2(p1[:, 1], p1[:, 0]))))
    assert np.abs(dth[late]).max() < 0.01
    assert np.abs(r["plant.v_forward"] - speed)[late].max() < 0.01
    assert r["plant.v_forward"].min() > 0.5
    # y stays at the O(h) level for the whole run: no drift over 24 laps
    ny = np.linalg.norm(vec2(r, "controller.y"), axis=1)
    assert ny[late].max() < 1e-3
    assert ny[t >= 250.0].max() <= 1.5 * ny[(t >= 20.0) & (t < 70.0)].max()


def test_constraint_force_is_the_centripetal_force_on_the_circle(run_scenario):
    """The no-slip constraint's multiplier, nominal run: on the circle lambda = M v Omega
    = 1 kg x 1 m/s x 0.5 rad/s = 0.5 N (the centripetal force r w^2 M)."""
    _, r = run_scenario("unicycle_nominal", record=RECORD)
    late = r.time >= 20.0
    assert np.abs(r["plant.constraint_force"][late] - 0.5).max() < 1e-8


@pytest.mark.parametrize("sets, when, rows", [
    # the target stops at the circle's centre (hover): the law must stop the robot
    (["exosystem.reference=2"], "at t = 14.08 s", True),
    # the robot starts at rest: singular at once
    (["plant.v0=0"], "at t = 0 s", False),
])
def test_zero_forward_speed_is_a_named_error_and_the_run_stops_cleanly(tmp_path, sets, when,
                                                                         rows):
    """Through the command line: the controller's named error (speed, v_min, time, the
    singular decoupling matrix), exit status non-zero, every whole row kept, no NaN."""
    out = tmp_path / "run"
    args = ["run", "unicycle_nominal", "--out", out, "--no-plots", "--quiet"]
    for s in sets:
        args += ["--set", s]
    rc, text = cli(*args, timeout=300)
    assert rc != 0, text
    assert "fltrack_unicycle_controller: forward speed |v| = " in text, text
    assert f"fell below v_min = 0.05 m/s {when}" in text, text
    assert "singular at zero forward speed v = 0" in text
    assert "Traceback" not in text
    lines = (out / "results.csv").read_text().splitlines()
    if rows:
        assert len(lines) > 200 and "nan" not in "".join(lines).lower()
        last = float(lines[-1].split(",")[0])
        assert 13.9 < last < 14.08
    else:
        assert len(lines) == 1   # the header: the run stopped before its first row
    assert (out / "error.txt").is_file()


def settle_time(r, tol=0.01):
    """The last time ||y|| is above tol (m)."""
    ny = np.linalg.norm(vec2(r, "controller.y"), axis=1)
    above = np.nonzero(ny > tol)[0]
    return float(r.time[above[-1]]) if len(above) else 0.0


def test_saturation_with_anti_windup_recovers_and_without_it_winds_up(run_scenario):
    """1 m start with force and torque limits (0.5 N, 3 N m; the unlimited run peaks at
    2.1 N and 36 N m).  Without anti-windup the force state, which is the command, winds up
    far outside the box (measured 3.33 N) and the speed dips to 0.46 m/s; with conditional
    integration the force state stays in the box and the speed above 0.95 m/s.  Recovery
    bound: once no command is at its limit any more (the last saturated step t_s) the loop
    is the nominal linear one again, so from t_s the error is the (s + p)^4 response from
    the recorded (int y, y, y', y'')(t_s), within the O(h) level of the nominal test
    (GAP_OVER_H h; measured: t_s = 2.66 s, gap 2.5e-4 m).  And it settles (||y|| < 1 cm)
    measurably sooner: 6.07 s against 11.63 s (asserted: in less than 0.7 times)."""
    record = RECORD + ["plant.force_applied", "plant.torque_applied", "controller.force",
                       "controller.torque", "controller.yI[1]", "controller.yI[2]"]
    _, off = run_scenario("unicycle_saturated", record=record)
    _, on = run_scenario("unicycle_saturated_aw", record=record)
    assert np.abs(off["controller.force"]).max() > 4 * 0.5          # wound up
    assert np.abs(on["controller.force"]).max() <= 0.5 + 1e-12     # held in the box
    assert np.abs(on["plant.force_applied"]).max() <= 0.5
    assert np.abs(on["plant.torque_applied"]).max() <= 3.0
    assert off["plant.v_forward"].min() < 0.6 and on["plant.v_forward"].min() > 0.9
    t_off, t_on = settle_time(off), settle_time(on)
    assert t_on < 0.7 * t_off, (t_on, t_off)
    # the recovery bound from the end of the saturation
    t = on.time
    sat = ((np.abs(on["controller.force"]) >= 0.5 - 1e-9)
           | (np.abs(on["controller.torque"]) >= 3.0))
    k = int(np.nonzero(sat)[0][-1]) + 1
    th, v, Om, F = (on[n][k] for n in ("plant.theta", "plant.v_forward", "plant.Omega",
                                       "controller.force"))
    e1, e2 = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    y = vec2(on, "controller.y")
    yd = vec2(on, "plant.v_world")[k] - vec2(on, "exosystem.target_vel")[k]
    ydd = F * e1 + v * Om * e2 - vec2(on, "exosystem.target_acc")[k]
    init = np.array([vec2(on, "controller.yI")[k], y[k], yd, ydd]).T
    a0, a1, a2, a3 = repeated_pole_coefficients(P)
    Am = np.zeros((4, 4))
    Am[:3, 1:] = np.eye(3)
    Am[3] = [-a0, -a1, -a2, -a3]
    lin = np.array([[(expm(Am * (s - t[k])) @ init[i])[1] for i in range(2)] for s in t[k::10]])
    gap = np.abs(y[k::10] - lin).max()
    print(f"t_s = {t[k]:.2f} s, gap {gap:.3g} m, settle {t_on:.2f} s / {t_off:.2f} s")
    assert gap <= GAP_OVER_H * 0.01, gap
