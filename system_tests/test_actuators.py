"""Actuator limits and anti-windup through the FMUs and the master (docs/actuators.md).

The scenarios case_iii_limited (no anti-windup) and case_iii_limited_aw (conditional
integration) are case (iii) -- M = 2 M0, I = 2 I0, the disturbances of case (ii), the paper's
pole (s + 5)^5 -- with the plant's limits: thrust in [0.2, 39.24] N, |tau| <= (55.49,
55.49, 16) N m (fltrack.ssp.quadrotor.limited_case), the circle at 0.1 rad/s, the virtual
structure on it, the vehicle upside down at rest 2 m beside the target.

Bounds, derived (docs/actuators.md, "Recovery"):

* **Recovery with anti-windup.**  While some command is clipped the linearization is
  inexact; once the last clipping ends (t_s; measured 2.95 s) the loop is the unlimited
  closed loop started from the state reached then, and its (s + 5)^5 transient decays as
  e^(-5 (t - t_s)) times a polynomial of degree 4; over the last 10 s (t - t_s > 27 s) it is
  below 1e-40 of its start, so ||y|| there is the level the unlimited loop keeps along the
  same reference and disturbances (the paper's mismatch bound, independent of the initial
  state).  Asserted: max ||y|| over [30, 40] s <= 2 x that of the same scenario without
  limits (run here; the factor 2 covers the co-simulation's O(h) part, which depends on the
  path: measured 0.0094 m against 0.0090 m).
* **Without anti-windup the loop does not recover**: the controller's thrust state winds up
  (f runs to > 1e5 N while 39.24 N act) and ||y|| grows without bound (measured 1145 m at
  40 s).  Asserted with a margin: its peak ||y|| >= 20 x the anti-windup run's (measured
  264x), its thrust command > 100 x thrust_max.
* Limits that never clip change nothing: case (iii) with limits on and a box no command
  reaches gives results identical, bit for bit, to case (iii) with limits off (the
  saturation of a command inside the box returns the command itself); the applied values
  equal the commands in every row.
"""
import numpy as np
import pytest

from fltrack.cli import main
from fltrack.ssp.quadrotor import LIMITED_THRUST, LIMITED_TORQUE

#: the columns compared between runs (everything but the time)
TORQUES = [f"torque_body[{i}]" for i in (1, 2, 3)]


def _norm_y(r):
    return np.linalg.norm(r.vector("controller.y"), axis=1)


def _applied(r):
    return np.column_stack([r["plant.thrust_applied"]]
                           + [r[f"plant.torque_applied_body[{i}]"] for i in (1, 2, 3)])


def _commands(r):
    return np.column_stack([r["controller.thrust"]] + [r[f"controller.{n}"] for n in TORQUES])


def _last_clipped(r):
    clipped = np.any(_applied(r) != _commands(r), axis=1)
    return r.time[clipped].max() if clipped.any() else None


@pytest.fixture(scope="module")
def limited_runs(run_case):
    runs = {}
    for name in ("case_iii_limited", "case_iii_limited_aw"):
        _, runs[name] = run_case(name, h=0.01)
    _, runs["unlimited"] = run_case("case_iii_limited_aw", h=0.01, overrides={
        "plant.limits": False, "controller.anti_windup": 0})
    return runs


def test_with_anti_windup_the_loop_recovers(limited_runs):
    aw, free = limited_runs["case_iii_limited_aw"], limited_runs["unlimited"]
    t = aw.time
    ny, ny_free = _norm_y(aw), _norm_y(free)
    t_s = _last_clipped(aw)
    assert t_s is not None and t_s < 10.0, t_s        # it saturated, and then stopped
    assert _last_clipped(free) is None
    level = ny_free[t >= 30.0].max()
    assert ny[t >= 30.0].max() <= 2.0 * level, (ny[t >= 30.0].max(), level)
    # the box holds: the applied values, and the controller's own thrust state (anti-windup)
    lo, hi = LIMITED_THRUST
    assert (aw["plant.thrust_applied"] >= lo).all() and (aw["plant.thrust_applied"] <= hi).all()
    assert (aw["controller.thrust"] >= lo).all() and (aw["controller.thrust"] <= hi).all()
    for i, m in enumerate(LIMITED_TORQUE, 1):
        assert np.abs(aw[f"plant.torque_applied_body[{i}]"]).max() <= m
    # the initial flip: upside down at t = 0, the thrust axis above the horizon (R33 > 0)
    # within 1 s, later than without limits (the clipped torques turn it more slowly:
    # measured 0.29 s against 0.08 s)
    flip, flip_free = (r.time[np.argmax(r["plant.R[3,3]"] > 0.0)] for r in (aw, free))
    assert aw["plant.R[3,3]"][0] == -1.0 and 0.0 < flip_free < flip < 1.0, (flip, flip_free)
    print(f"\nanti-windup: peak ||y|| {ny.max():.4g} m at {t[ny.argmax()]:.2f} s, last clipped "
          f"{t_s:.2f} s, ||y|| over [30, 40] s {ny[t >= 30.0].max():.4g} m (unlimited "
          f"{level:.4g} m, peak {ny_free.max():.4g} m); R33 > 0 at {flip:.2f} s "
          f"({flip_free:.2f} s unlimited)")


def test_without_anti_windup_the_overshoot_is_far_larger(limited_runs):
    aw, plain = limited_runs["case_iii_limited_aw"], limited_runs["case_iii_limited"]
    peak_aw, peak = _norm_y(aw).max(), _norm_y(plain).max()
    assert peak >= 20.0 * peak_aw, (peak, peak_aw)
    assert np.abs(plain["controller.thrust"]).max() > 100.0 * LIMITED_THRUST[1]
    # the plant really clipped it: what acted stayed in the box
    assert plain["plant.thrust_applied"].max() <= LIMITED_THRUST[1]
    print(f"\nno anti-windup: peak ||y|| {peak:.4g} m ({peak / peak_aw:.0f}x), thrust command "
          f"up to {np.abs(plain['controller.thrust']).max():.4g} N")


def test_limits_that_never_clip_change_nothing(run_case):
    _, off = run_case("case_iii", h=0.01, stop=10.0, record=["plant.thrust_applied"])
    wide = {"plant.limits": True, "plant.thrust_min": -1e9, "plant.thrust_max": 1e9,
            **{f"plant.torque_max[{i}]": 1e9 for i in (1, 2, 3)}}
    _, on = run_case("case_iii", h=0.01, stop=10.0, overrides=wide,
                     record=["plant.thrust_applied"])
    assert off.columns == on.columns
    assert np.array_equal(off.data, on.data)
    assert np.array_equal(on["plant.thrust_applied"], on["controller.thrust"])


@pytest.mark.parametrize("bad, name, words", [
    ({"plant.thrust_max": "0"}, "thrust_max", "must be > thrust_min"),
    ({"plant.torque_max[2]": "-1"}, "torque_max[2]", "must be > 0"),
    ({"controller.anti_windup": "5"}, "anti_windup", "unknown anti-windup mode 5"),
])
def test_bad_limits_stop_the_run_with_a_named_error(fmus, tmp_path, bad, name, words):
    sets = [a for k, v in bad.items() for a in ("--set", f"{k}={v}")]
    code = main(["run", "case_iii_limited_aw", "--stop-time", "1", "--quiet", "--no-plots",
                 "--out", str(tmp_path), *sets])
    assert code == 1
    text = (tmp_path / "error.txt").read_text()
    assert f"'{name}'" in text and words in text, text


def test_the_c_plant_saturates_as_the_python_plant(run_scenario, c_plant_fmu, limited_runs):
    """The independent C plant (its own saturation, RK4 + projection) in the loop with
    anti-windup: the same recovery bound, and the path within the integrators' difference
    (both 4th order, max_substep 10 ms; case (iii) without limits: 4.9e-6 m,
    test_c_plant_loop.py; the clipping's switching times may move by a step here)."""
    _, c = run_scenario("case_iii_limited_aw_cplant", h=0.01,
                        record=["plant.thrust_applied", "plant.R[3,3]"])
    py, free = limited_runs["case_iii_limited_aw"], limited_runs["unlimited"]
    t = c.time
    level = _norm_y(free)[free.time >= 30.0].max()
    assert _norm_y(c)[t >= 30.0].max() <= 2.0 * level
    assert c["plant.thrust_applied"].max() <= LIMITED_THRUST[1]
    diff = np.abs(c.vector("plant.o_world") - py.vector("plant.o_world")).max()
    print(f"\nC plant vs Python plant, anti-windup run: max |o_C - o_Py| = {diff:.3g} m")
    assert diff < 1e-2


def test_the_applied_outputs_make_no_loop_unless_read(fmus):
    """The applied thrust and torques have direct feedthrough from the commands; an output
    the master does not read (not connected, not recorded) orders nothing, so case (iii)
    keeps the order plant, exosystem, controller without a loop (and its numbers); recorded,
    the plant must be read after the controller's commands reach it: the master then solves
    {plant, controller} as a loop so that what it records is consistent."""
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario("case_iii")
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    assert sim.coupling.loops == [] and sim.coupling.order == ["plant", "exosystem",
                                                               "controller"]
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record + ["plant.thrust_applied"])
    assert sim.coupling.loops == [["plant", "controller"]]
