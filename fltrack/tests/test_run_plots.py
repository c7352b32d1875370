"""The plots of a vehicle's run and the applied-command figures, on synthetic results with
known answers (issue 24): the attitude (tilt, heading, angle from the target attitude), the
per-axis error, the transient panel's title, the applied commands and the limit lines, the
titles naming the overrides, the rows at a limit (streamed = read whole)."""
import csv

import numpy as np
import pytest

from fltrack.studies.attitude import (angle_from_psi_deg, attitude_figure, attitude_series,
                                      heading_deg, tilt_deg)
from fltrack.studies.metrics import RunMetrics, summary
from fltrack.studies.plots import errors_figure, inputs_figure, recorded_note, run_title
from fltrack.studies.results import Results
from fltrack.studies.saturation import actuator_limits, applied_name

pytestmark = pytest.mark.unit

LIMITS = {"plant.thrust_applied": [0.2, 3.0],
          **{f"plant.torque_applied_body[{i}]": [-1.5, 1.5] for i in (1, 2, 3)}}


def _flip(n=201, dt=0.05):
    """A quadrotor-like run: R(t) = rotation about the body x axis by pi (1 - t/T) -- upside
    down at t = 0, upright at the end -- then a yaw of 30 deg about the world z axis
    (heading 30 deg throughout); o_world off the target by (0.3 sin t, -0.2, 0.1 t); thrust
    and torques that cross the limits of LIMITS, the plant's applied values clipped."""
    t = np.arange(n) * dt
    a = np.pi * (1 - t / t[-1])
    psi = np.radians(30.0)
    cols = {"time": t}
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    R = np.stack([Rz @ np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
                  for x in a])
    target = np.stack([10 * np.cos(t), 10 * np.sin(t), np.ones(n)], axis=1)
    err = np.stack([0.3 * np.sin(t), np.full(n, -0.2), 0.1 * t], axis=1)
    for i in (1, 2, 3):
        cols[f"plant.o_world[{i}]"] = target[:, i - 1] + err[:, i - 1]
    for i in (1, 2, 3):
        cols[f"exosystem.target_pos[{i}]"] = target[:, i - 1]
    cols["controller.thrust"] = 1.5 + 2.0 * np.sin(t)          # -0.5 .. 3.5 N
    for i in (1, 2, 3):
        cols[f"controller.torque_body[{i}]"] = i * np.cos(t)    # |tau_3| up to 3 N m
    cols["plant.thrust_applied"] = np.clip(cols["controller.thrust"], 0.2, 3.0)
    for i in (1, 2, 3):
        cols[f"plant.torque_applied_body[{i}]"] = np.clip(cols[f"controller.torque_body[{i}]"],
                                                          -1.5, 1.5)
    for i in (1, 2, 3):
        for j in (1, 2, 3):
            cols[f"plant.R[{i},{j}]"] = R[:, i - 1, j - 1]
    return cols, err


def _results(tmp_path, cols):
    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as fh:     # "plant.R[3,3]" is quoted, as the master does
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(list(cols))
        for k in range(len(cols["time"])):
            w.writerow([repr(float(v[k])) for v in cols.values()])
    return Results(path)


def test_an_upside_down_start_has_a_tilt_of_180_deg_at_t_0(tmp_path):
    """R(0) = Rz(30 deg) diag(1, -1, -1): the body z axis points down, 180 deg exactly; the
    tilt then follows the flip angle pi (1 - t/T) (the yaw does not tilt: 1e-9 deg is
    rounding of arctan2 on entries of unit size); the heading is the yaw, 30 deg."""
    cols, _ = _flip()
    r = _results(tmp_path, cols)
    series = {label.split(":")[0]: deg for label, _, deg in attitude_series(r)}
    assert series["tilt"][0] == 180.0
    t = r.time
    assert np.max(np.abs(series["tilt"] - np.degrees(np.pi * (1 - t / t[-1])))) < 1e-9
    assert np.max(np.abs(series["heading of the body x axis"] - 30.0)) < 1e-9
    # R[3,3] alone (what the limited scenarios record): arccos, 180 at t = 0 too
    assert tilt_deg(np.array([-1.0, 0.0, 1.0])).tolist() == [180.0, 90.0, 0.0]
    fig = attitude_figure(r, "a title", window=1.0, note="the recorded rows (every 0.05 s)")
    line = fig.axes[0].get_lines()[0]
    assert np.array_equal(line.get_ydata(), series["tilt"]) and line.get_ydata()[0] == 180.0
    # the transient panel: the first second's rows only, marked
    inset = fig.axes[1].get_lines()[0]
    assert inset.get_marker() == "." and inset.get_xdata()[-1] <= 1.0 + 1e-12
    assert "first 1 s: the recorded rows (every 0.05 s)" in fig.axes[1].get_title()
    assert fig._suptitle.get_text() == "a title"


def test_no_attitude_recorded_no_attitude_plot(tmp_path):
    cols, _ = _flip()
    r = _results(tmp_path, {k: v for k, v in cols.items() if ".R[" not in k})
    assert attitude_series(r) == [] and attitude_figure(r) is None


def test_the_angle_from_the_target_attitude_and_the_heading():
    """Psi = 1 - cos(angle): the angle back to 1e-12 deg over 0..180 deg (arcsin form);
    the heading unwrapped through +-180 deg."""
    a = np.linspace(0.0, np.pi, 181)
    assert np.max(np.abs(angle_from_psi_deg(1 - np.cos(a)) - np.degrees(a))) < 1e-12
    yaw = np.radians(np.arange(0, 720, 10.0))
    assert np.max(np.abs(heading_deg(np.cos(yaw), np.sin(yaw)) - np.degrees(yaw))) < 1e-9


def test_the_error_plot_has_the_per_axis_error_and_a_transient_panel_of_the_recorded_rows(
        tmp_path):
    cols, err = _flip()
    r = _results(tmp_path, cols)
    fig = errors_figure(r, "t", step=0.01, window=2.0)
    main, inset, per = fig.axes
    lines = per.get_lines()
    for k in range(3):           # o - target per axis: the offsets put in, to rounding
        assert np.max(np.abs(lines[k].get_ydata() - err[:, k])) < 1e-12
    assert inset.get_lines()[0].get_marker() == "."
    assert inset.get_lines()[0].get_xdata()[-1] <= 2.0 + 1e-12
    assert inset.get_title() == ("first 2 s: the recorded rows (every 0.05 s); the step is "
                                 "0.01 s: 4 of every 5 steps not recorded")
    assert recorded_note(r.time, 0.05) == "the recorded rows (every 0.05 s)"
    assert recorded_note(r.time, None) == "the recorded rows (every 0.05 s)"


def test_inputs_show_the_applied_commands_and_the_limit_lines_at_the_parameters(tmp_path):
    cols, _ = _flip()
    r = _results(tmp_path, cols)
    fig = inputs_figure(r, "t", LIMITS)
    a1, a2 = fig.axes[:2]
    limit = lambda ax: sorted({float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_gid() == "limit"})  # noqa: E731
    assert limit(a1) == [0.2, 3.0] and limit(a2) == [-1.5, 1.5]
    dashed = [ln for ln in a1.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 1 and np.array_equal(dashed[0].get_ydata(), r["plant.thrust_applied"])
    assert len([ln for ln in a2.get_lines() if ln.get_linestyle() == "--"]) == 3
    # the legend says how many rows were at a limit (counted here from the columns)
    hit = (r["plant.thrust_applied"] == 0.2) | (r["plant.thrust_applied"] == 3.0)
    assert a1.get_legend().get_title().get_text() == (
        f"applied at a limit in {int(hit.sum())} of {len(hit)} recorded rows")
    assert 0 < hit.sum() < len(hit)
    # the flip's panel (commanded torques 10 x what follows) says what its points are
    spiky = dict(cols)
    spiky["controller.torque_body[1]"] = np.where(r.time < 0.5, 40.0, 1.0)
    fig3 = inputs_figure(_results(tmp_path, spiky), "t", LIMITS, step=0.01)
    assert len(fig3.axes) == 3 and fig3.axes[2].get_title() == (
        "the initial transient at full scale: the recorded rows (every 0.05 s); "
        "the step is 0.01 s: 4 of every 5 steps not recorded")
    # without limits: no limit line (a run whose actuators do not saturate)
    assert not [ln for ln in inputs_figure(r).axes[0].get_lines() if ln.get_gid() == "limit"]


def test_the_title_names_the_overrides():
    title = run_title("case_iii", "gauss-seidel, h = 0.01 s",
                      {"plant.limits": True, "plant.thrust_max": 39.24, "controller.anti_windup": 1})
    assert title.startswith("case_iii (gauss-seidel, h = 0.01 s)\n--set ")
    assert "plant.limits=true, plant.thrust_max=39.24, controller.anti_windup=1" in title
    assert run_title("case_iii", "s", {}) == "case_iii (s)"


def test_the_summary_counts_the_rows_at_and_beyond_a_limit_streamed_as_read_whole(tmp_path):
    """The applied peaks, the rows at a limit and those commanding beyond one, counted here
    from the columns; streamed in blocks of 7 rows the same as read whole (a sum of 0/1)."""
    cols, _ = _flip()
    r = _results(tmp_path, cols)
    s = summary(r, limits=LIMITS)
    f, fa = r["controller.thrust"], r["plant.thrust_applied"]
    tau = np.stack([r[f"controller.torque_body[{i}]"] for i in (1, 2, 3)], axis=1)
    ta = np.stack([r[f"plant.torque_applied_body[{i}]"] for i in (1, 2, 3)], axis=1)
    at = (fa == 0.2) | (fa == 3.0) | np.any(np.abs(ta) == 1.5, axis=1)
    out = (f < 0.2) | (f > 3.0) | np.any(np.abs(tau) > 1.5, axis=1)
    assert s["rows_at_limit"] == int(at.sum()) and s["rows_beyond_limit"] == int(out.sum())
    assert s["peak_thrust_applied"] == 3.0 and s["min_thrust_applied"] == 0.2
    assert s["peak_torque_applied"] == 1.5 and s["peak_thrust"] == round(float(np.abs(f).max()), 12)
    m = RunMetrics(last=10.0, block=7, limits=LIMITS)
    m.begin(r.columns)
    for row in r.data:
        m.row(list(row))
    figures = m.figures()
    assert {k: figures[k] for k in ("rows_at_limit", "rows_beyond_limit")} == {
        "rows_at_limit": s["rows_at_limit"], "rows_beyond_limit": s["rows_beyond_limit"]}
    # no limits known: the applied peaks, no counts
    s0 = summary(r)
    assert "rows_at_limit" not in s0 and s0["peak_thrust_applied"] == 3.0


def test_the_applied_names_and_the_limits_from_the_parameters():
    """The limited quadrotor's system, its parameter set and an override, the model
    descriptions from the contracts: the limits are the set's, the override's where given;
    limits off (the set's own switch overridden): none."""
    from fltrack.blocks import block
    from fltrack.master.model_info import model_info_from_interface
    from fltrack.master.system import read_with_parameters
    from fltrack.studies.scenario import load_scenario, with_options
    assert [applied_name(n) for n in ("thrust", "torque_body[2]", "torque", "force_body[1]",
                                      "force")] == [
        "thrust_applied", "torque_applied_body[2]", "torque_applied", "force_applied_body[1]",
        "force_applied"]
    sc = with_options(load_scenario("case_iii_limited_aw"), overrides={"plant.thrust_max": 30.0})
    sysdef, params = read_with_parameters(sc.system_def(), sc.parameter_sets())
    infos = {c.name: model_info_from_interface(block({"plant": "plant", "controller": "controller",
                                                      "exosystem": "exosystem"}[c.name]).interface)
             for c in sysdef.components}
    lim = actuator_limits(sysdef, params, infos)
    tm = params["plant"]["torque_max[1]"].value
    assert lim == {"plant.thrust_applied": [0.2, 30.0],
                   "plant.torque_applied_body[1]": [-tm, tm],
                   "plant.torque_applied_body[2]": [-tm, tm],
                   "plant.torque_applied_body[3]": [-16.0, 16.0]}
    off = with_options(sc, overrides={"plant.limits": False})
    _, params = read_with_parameters(sysdef, off.parameter_sets())
    assert actuator_limits(sysdef, params, infos) == {}


def test_a_planar_vehicles_theta_as_its_plant_records_it(tmp_path):
    """The unicycle's theta (its commands force and torque make it the unicycle): in degrees,
    labelled with its plant contract's description, not wrapped (it counts the turns)."""
    from fltrack.ssp.vehicles import vehicle
    t = np.arange(101) * 0.1
    cols = {"time": t, "plant.o_world[1]": np.cos(t), "plant.o_world[2]": np.sin(t),
            "exosystem.target_pos[1]": np.cos(t), "exosystem.target_pos[2]": np.sin(t),
            "exosystem.target_pos[3]": np.zeros_like(t), "plant.theta": 0.8 * t,
            "controller.force": np.sin(t), "controller.torque": np.cos(t)}
    r = _results(tmp_path, cols)
    uni = vehicle("unicycle")
    [(label, source, deg)] = attitude_series(r, uni)
    assert label == f"unicycle: {uni.interfaces['plant'].var('theta').description}"
    assert source == "plant.theta" and np.max(np.abs(deg - np.degrees(0.8 * t))) < 1e-12
    assert deg[-1] > 360.0
