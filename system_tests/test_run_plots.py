"""A saturated run's plots and figures, end to end (issue 24): case (iii) with actuator limits
and anti-windup on the compiled FMU set (case_iii_limited_aw_compiled, the first 5 s: the
flip and the clipping are over by 3 s, docs/actuators.md), written by ``run_scenario`` as
``fltrack run`` does, with an override.

What is asserted: attitude.png is written and the tilt of the upside-down start is 180 deg
at t = 0; the limits in force are the parameter set's (and summary.json says them); the
applied peaks equal the limits (the thrust and the roll/pitch torques are clipped in the
flip: the commanded torques are 40-100 times the limit there); rows at and beyond a limit are
counted; inputs.png's limit lines sit at the parameters' values; every plot's title names
the override."""
import struct

import numpy as np

from fltrack.ssp.files import read_ssv
from fltrack.studies.attitude import attitude_series
from fltrack.studies.plots import inputs_figure
from fltrack.studies.results import Results
from fltrack.studies.run import run_scenario
from fltrack.studies.scenario import load_scenario, with_options


def _png_text(path):
    """{keyword: text} of a PNG's tEXt chunks (the standard library: length, type, data, CRC)."""
    data, out, k = path.read_bytes(), {}, 8
    while k < len(data):
        (n,), kind = struct.unpack(">I", data[k:k + 4]), data[k + 4:k + 8]
        if kind == b"tEXt":
            key, _, text = data[k + 8:k + 8 + n].partition(b"\0")
            out[key.decode("latin-1")] = text.decode("latin-1")
        k += 12 + n
    return out


def test_a_saturated_run_on_the_compiled_set_plots_the_flip_the_limits_and_the_overrides(
        compiled_fmus, tmp_path):
    sc = with_options(load_scenario("case_iii_limited_aw_compiled"), stop=5.0,
                      overrides={"controller.anti_windup": 1})
    report = run_scenario(sc, tmp_path / "out", gif=False)
    assert report.result.error is None
    info = report.summary
    names = {p.name for p in report.files}
    assert {"path3d.png", "errors.png", "attitude.png", "inputs.png"} <= names
    r = Results(tmp_path / "out" / "results.csv")
    # the compiled set's FMUs ran (all three blocks are compiled), not the Python ones
    assert all(p.endswith(f"fmus/compiled/{c}.fmu") for c, p in info["fmus"].items()), info["fmus"]
    # the flip: upside down at t = 0 (R[3,3] = -1), 180 deg; upright (below 90 deg) by 0.5 s
    tilt = dict((label.split(":")[0], deg) for label, _, deg in attitude_series(r))["tilt"]
    assert tilt[0] == 180.0 and tilt[r.time <= 0.5].min() < 90.0
    # the limits in force: the parameter set's
    ssv = read_ssv(sc.parameter_files[0])
    tm = [ssv[f"plant.torque_max[{i}]"].value for i in (1, 2, 3)]
    assert info["actuator_limits"] == {
        "plant.thrust_applied": [ssv["plant.thrust_min"].value, ssv["plant.thrust_max"].value],
        **{f"plant.torque_applied_body[{i}]": [-tm[i - 1], tm[i - 1]] for i in (1, 2, 3)}}
    assert info["peak_thrust_applied"] == ssv["plant.thrust_max"].value
    assert info["peak_torque_applied"] == round(max(tm[:2]), 12)
    assert info["peak_torque"] > 40 * tm[0]          # the commanded flip torques
    assert 0 < info["rows_beyond_limit"] <= info["rows_at_limit"] < info["rows"]
    # inputs.png's limit lines at the parameters' values
    fig = inputs_figure(r, "", info["actuator_limits"])
    lines = lambda ax: sorted({float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_gid() == "limit"})  # noqa: E731
    assert lines(fig.axes[0]) == [ssv["plant.thrust_min"].value, ssv["plant.thrust_max"].value]
    assert lines(fig.axes[1]) == sorted({-tm[0], tm[0], -tm[2], tm[2]})
    assert np.array_equal(fig.axes[0].get_lines()[1].get_ydata(), r["plant.thrust_applied"])
    # every plot's title names the override (the PNG's Title text chunk holds the title)
    for name in ("path3d.png", "errors.png", "attitude.png", "inputs.png"):
        title = _png_text(tmp_path / "out" / name)["Title"]
        assert title.startswith("case_iii_limited_aw_compiled (gauss-seidel, h = 0.01 s)")
        assert "--set controller.anti_windup=1" in title, (name, title)
