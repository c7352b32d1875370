"""The sweep maps' numbers on synthetic result tables (no FMU): the power-law fit and its
standard error, the boundary extraction, reading a table (torn last row, Parquet), which
maps a table's axes give, and the linear theory the docs quote."""
import csv
import json
import math
import warnings

import numpy as np
import pytest

from fltrack.studies.sweep import maps, theory

pytestmark = pytest.mark.unit

HEAD = ["run", "key"]
TAIL = list(maps.RESULT_COLUMNS)


def _write(path, axes, rows):
    """rows: (axis values..., status, max_y_last) -> a runs.csv in the engine's columns."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEAD + axes + TAIL)
        for k, r in enumerate(rows):
            *vals, status, y = r
            w.writerow([k, f"k{k}", *vals, status, "" if status != "diverged" else "why",
                        "" if y is None else y, "" if y is None else 1.1 * y, 10.0, 5.0,
                        40.0, 0.2, "w0"])
    return path


def test_fit_recovers_an_exact_power_law_with_zero_error():
    p = np.array([3.0, 4.0, 5.0, 6.0])
    f = maps.fit_power_law(p, 950.0 * p ** -3.18)
    assert f["exponent"] == pytest.approx(-3.18, abs=1e-12)
    assert f["C"] == pytest.approx(950.0, rel=1e-10)
    assert f["stderr"] == pytest.approx(0.0, abs=1e-10) and f["n"] == 4


def test_fit_standard_error_is_the_textbook_one():
    """Noise of known size: the slope's standard error is s / sqrt(Sxx) (checked against the
    covariance scipy's linregress reports) and the exponent lies within 3 of them."""
    from scipy.stats import linregress
    rng = np.random.default_rng(3)
    p = np.geomspace(2.0, 10.0, 12)
    y = 7.0 * p ** -2.5 * np.exp(rng.normal(0.0, 0.05, p.size))
    f = maps.fit_power_law(p, y)
    ref = linregress(np.log(p), np.log(y))
    assert f["exponent"] == pytest.approx(ref.slope, rel=1e-12)
    assert f["stderr"] == pytest.approx(ref.stderr, rel=1e-10)
    assert abs(f["exponent"] + 2.5) < 3 * f["stderr"]


def test_fit_leaves_out_bad_points_and_needs_two_distinct_x():
    assert maps.fit_power_law([5.0, 5.0], [1.0, 2.0]) is None
    f = maps.fit_power_law([1.0, 2.0, 4.0, 8.0], [1.0, 0.25, math.nan, 0.0])
    assert f["n"] == 2 and f["exponent"] == pytest.approx(-2.0) and math.isnan(f["stderr"])


def test_boundary_finds_each_row_s_transition():
    """Stable below p* = 7.5 at h = 5, 10 ms and below 6.5 at 20 ms; one row regains."""
    x, y, ok = [], [], []
    for h, crit in ((0.005, 7.5), (0.01, 7.5), (0.02, 6.5)):
        for p in (3.0, 4.0, 5.0, 6.0, 7.0, 8.0):
            x.append(p), y.append(h), ok.append(p < crit)
    for p, good in ((1.0, False), (2.0, True), (3.0, True), (4.0, False)):
        x.append(p), y.append(0.05), ok.append(good)
    rows = maps.boundary(x, y, ok)
    assert [r["y"] for r in rows] == [0.005, 0.01, 0.02, 0.05]
    assert rows[0]["transitions"] == [(7.0, 8.0, "lost")]
    assert rows[2]["transitions"] == [(6.0, 7.0, "lost")]
    assert rows[3]["transitions"] == [(1.0, 2.0, "regained"), (3.0, 4.0, "lost")]
    assert maps.limit(rows) == [(0.005, 7.0, 8.0), (0.01, 7.0, 8.0), (0.02, 6.0, 7.0)]


def test_boundary_counts_a_mixed_point_as_lost_and_a_stable_row_as_none():
    rows = maps.boundary([1, 2, 2, 3, 1, 2], [0, 0, 0, 0, 1, 1], [1, 1, 0, 1, 1, 1])
    assert rows[0]["transitions"] == [(1.0, 2.0, "lost"), (2.0, 3.0, "regained")]
    assert rows[1]["transitions"] == [] and maps.limit(rows[1:]) == [(1.0, None, None)]


def test_read_table_drops_a_torn_last_row_and_names_a_bad_one(tmp_path):
    path = _write(tmp_path / "runs.csv", ["controller.pole"],
                  [(4.0, "bounded", 11.4), (5.0, "bounded", 5.55)])
    text = path.read_text()
    path.write_text(text + "2,k2,6.0,bound")                   # killed mid-row
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        t = maps.read_table(tmp_path)
    assert t.n == 2 and "incomplete row" in str(w[0].message)
    assert t.axes == ["controller.pole"] and list(t["status"]) == ["bounded", "bounded"]
    lines = text.splitlines()
    path.write_text("\n".join([lines[0], lines[1][:-3], lines[2]]) + "\n")
    with pytest.raises(maps.MapError, match="line 2"):
        maps.read_table(path)
    with pytest.raises(maps.MapError, match="no result table"):
        maps.read_table(tmp_path / "nowhere")
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(maps.MapError, match="no column status"):
        maps.read_table(tmp_path / "other.csv")


def test_parquet_reads_as_csv(tmp_path):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq
    _write(tmp_path / "runs.csv", ["controller.pole"], [(4.0, "bounded", 11.4), (8.0, "diverged", None)])
    t = maps.read_table(tmp_path / "runs.csv")
    cols = {k: (v.tolist() if v.dtype.kind == "f" else list(v)) for k, v in t.columns.items()}
    pq.write_table(pa.table(cols), tmp_path / "runs.parquet")
    assert maps.read_table(tmp_path).path.suffix == ".csv"   # the folder: the live CSV first
    (tmp_path / "runs.csv").unlink()
    t2 = maps.read_table(tmp_path)
    assert t2.path.suffix == ".parquet" and t2.axes == t.axes
    assert np.array_equal(t2["max_y_last"], t["max_y_last"], equal_nan=True)


def test_maps_written_for_the_axes_present(tmp_path):
    """(p, h) grid: the bound plot and the (p, h) status map, with the fitted exponents
    per step and the boundary per step in maps.json; an attitude x offset grid: the region
    of attraction; random axes: the Monte-Carlo figure."""
    rows = []
    for h, crit in ((0.005, 7.5), (0.01, 7.5), (0.02, 6.5)):
        for p in (3.0, 4.0, 5.0, 6.0, 7.0, 8.0):
            rows.append((p, h, "bounded", 950.0 * p ** -3.2) if p < crit else (p, h, "diverged", None))
    path = _write(tmp_path / "ph.csv", ["controller.pole", "experiment.step"], rows)
    out = maps.write_maps(path, tmp_path / "ph")
    assert [p.name for p in out] == ["pole_bound.png", "divergence_pole_step.png", "maps.json"]
    info = json.loads(out[-1].read_text())
    fits = [f for f in info["fits"] if f["metric"] == "max_y_last"]
    assert [f["group"] for f in fits] == ["h = 0.005", "h = 0.01", "h = 0.02"]
    assert all(f["exponent"] == pytest.approx(-3.2) for f in fits)
    (b,) = info["boundaries"]
    assert b["along"] == "controller.pole" and b["per"] == "experiment.step"
    assert [r["transitions"] for r in b["rows"]] == [[[7.0, 8.0, "lost"]]] * 2 + [[[6.0, 7.0, "lost"]]]

    rows = [(a, d, "bounded" if d < 30.0 - 5 * a else "diverged", 1.0 if d < 30.0 - 5 * a else None)
            for a in (0.0, 1.0, 2.0) for d in (0.0, 10.0, 20.0, 40.0)]
    path = _write(tmp_path / "roa.csv", ["attitude_angle", "offset"], rows)
    out = maps.write_maps(path, tmp_path / "ph")             # the (p, h) maps go
    assert sorted(p.name for p in (tmp_path / "ph").iterdir()) == [
        "maps.json", "region_of_attraction.png"]
    out = maps.write_maps(path, tmp_path / "roa")
    assert [p.name for p in out] == ["region_of_attraction.png", "maps.json"]
    info = json.loads(out[-1].read_text())
    (b,) = info["boundaries"]
    assert b["along"] == "offset" and [r["transitions"] for r in b["rows"]] == [
        [[20.0, 40.0, "lost"]], [[20.0, 40.0, "lost"]], [[10.0, 20.0, "lost"]]]

    rng = np.random.default_rng(0)
    rows = [(m, "bounded", 5.0 * m) for m in rng.uniform(1.0, 3.0, 40)]
    out = maps.write_maps(_write(tmp_path / "mc.csv", ["plant.M"], rows), tmp_path / "mc")
    assert [p.name for p in out] == ["monte_carlo.png", "maps.json"]
    mc = json.loads(out[-1].read_text())["monte_carlo"]
    assert mc["counts"]["bounded"] == 40 and mc["max"] == pytest.approx(max(r[2] for r in rows))


def test_labels_carry_units_from_the_interface():
    assert maps.label("plant.M") == "plant.M [kg]"
    assert maps.label("plant.I[1,1]") == "plant.I[1,1] [kg.m2]"
    assert maps.label("plant.dist_accel_world[1]") == "plant.dist_accel_world[1] [m/s2]"
    assert "[s]" in maps.label("experiment.step") and "[1/s]" in maps.label("controller.pole")


def test_theory_mass_mismatch_bound_and_its_limits():
    """p = 5, M = 2 M0: 5.4334 m (docs/math.md); the slope tends to -3 for p >> w; the
    stable mass ratios do not depend on p (the scaled polynomial's roots)."""
    assert theory.mass_mismatch_bound(5.0, 2.0) == pytest.approx(5.4334, abs=1e-4)
    assert theory.local_exponent(40.0, 80.0, 2.0) == pytest.approx(-3.0, abs=0.01)
    assert theory.mass_mismatch_bound(60.0, 2.0) == pytest.approx(
        theory.asymptotic_bound(60.0, 2.0), rel=0.01)
    lo, hi = theory.stable_mass_ratios()
    for p in (2.0, 5.0, 9.0):
        for r, stable in ((0.98 * lo, False), (1.02 * lo, True), (0.98 * hi, True), (1.02 * hi, False)):
            a0, a1, a2, a3, a4 = (p ** 5, 5 * p ** 4, 10 * p ** 3, 10 * p ** 2, 5 * p)
            mu = 1.0 / r
            roots = np.roots([1.0, a4, a3, mu * a2, mu * a1, mu * a0])
            assert (roots.real.max() < 0) == stable, (p, r)
            assert theory.growth_rate(p, r) == pytest.approx(roots.real.max(), rel=1e-9, abs=1e-12)


def test_fltrack_maps_redraws_from_a_folder_and_names_a_missing_table(tmp_path, capsys):
    from fltrack import cli
    rows = [(p, "bounded", 950.0 * p ** -3.2) for p in (3.0, 4.0, 5.0)]
    _write(tmp_path / "runs.csv", ["controller.pole"], rows)
    assert cli.main(["maps", str(tmp_path), "--out", str(tmp_path / "m")]) == 0
    out = capsys.readouterr().out
    assert "pole_bound.png" in out and (tmp_path / "m" / "pole_bound.png").stat().st_size > 10000
    fit = json.loads((tmp_path / "m" / "maps.json").read_text())["fits"][0]
    assert fit["exponent"] == pytest.approx(-3.2)
    assert cli.main(["maps", str(tmp_path / "none")]) == 2
    assert "no result table" in capsys.readouterr().err


def test_monte_carlo_draws_diverged_runs_as_diverged(tmp_path):
    """Diverged runs carry the max ||y|| of a window cut short (here 1.0 m, inside the
    bounded cloud of 5-15 m, and 1e17 m): no bound.  They are drawn at the top of each
    panel with their count in the legend, never among the bounded; the axes stay at the
    bounded range (1e17 does not stretch them); the statistics say they are over the
    runs that stayed bounded and how many were left out."""
    rng = np.random.default_rng(0)
    rows = [(m, "bounded", 5.0 * m) for m in rng.uniform(1.0, 3.0, 40)]
    rows += [(0.51, "diverged", 1.0), (0.55, "diverged", 1e17), (0.52, "error", None)]
    table = maps.read_table(_write(tmp_path / "mc.csv", ["plant.M"], rows))
    stats = {}
    fig = maps.monte_carlo_figure(table, ["plant.M"], 10.0, stats)
    try:
        assert stats["counts"] == {"converged": 0, "bounded": 40, "diverged": 2, "error": 1}
        assert stats["statistics_over"] == 40 and stats["left_out"] == 3
        assert stats["max"] == pytest.approx(max(r[2] for r in rows[:40]))
        hist, scatter = fig.axes[:2]
        assert "over the 40 that stayed bounded (3 left out)" in hist.get_title()
        top = 3.0 * stats["max"]
        drawn = {}
        for coll in scatter.collections:
            drawn[coll.get_label().split(" ")[0]] = coll.get_offsets()
        assert len(drawn["bounded"]) == 40 and drawn["bounded"][:, 1].max() == stats["max"]
        assert sorted(drawn["diverged"][:, 0]) == [0.51, 0.55]
        assert list(drawn["diverged"][:, 1]) == [top, top]          # not at 1.0, not at 1e17
        assert list(drawn["error"][:, 1]) == [top]
        assert scatter.get_ylim()[1] < 10 * top
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_a_state_that_became_non_finite_is_a_divergence():
    """The plant's own check (rigid_body.NONFINITE_TEXT, run 624 of the 1,000-sample Monte
    Carlo: M = 0.514) and the ME instance's non-finite derivatives are divergences, with
    the message as the reason; another failure stays an error."""
    from fltrack.master import MasterError
    from fltrack.rigid_body import NONFINITE_TEXT
    from fltrack.studies.sweep.engine import classify
    ctx = {"converged": 0.05, "bounded": 1000.0}
    msg = "component 'plant': " + NONFINITE_TEXT % (0.17, 0.01)
    assert classify(MasterError(msg), {}, ctx) == ("diverged", msg)
    assert classify(MasterError("fmi2DoStep returned fmi2Error"), {}, ctx)[0] == "error"


def test_a_mass_scale_is_not_called_a_mass_ratio_in_the_legends():
    """The example sweep's mass_ratio axis scales case (iii)'s plant.M, which is 2 M0: a
    legend "M/M0 = 1.25" would say 1.25 where M/M0 is 2.5."""
    assert maps._short("mass_ratio") == "M scale"
    assert "M/M" not in maps.xname_symbol("mass_ratio")
    assert "scale" in maps.label("mass_ratio")
