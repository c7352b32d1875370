"""Theorem 1 through the sweep engine (fltrack.studies.sweep.run_sweep) and the real
compiled FMUs, on small grids; the maps' fit (fltrack.studies.sweep.maps) reads the tables.

The yardsticks (fltrack.studies.sweep.theory, docs/robustness.md):

* pure mass mismatch mu = M0/M: the steady output error is the frequency response
  Y = s F / P_mu(s) of the linear error dynamics at the reference's w = 1 rad/s, with
  P_mu(s) = s^5 + a4 s^4 + a3 s^3 + mu (a2 s^2 + a1 s + a0) and (s + p)^5: 10.78, 5.43,
  3.15 m for p = 4, 5, 6 at M = 2 M0 (falling as p^-3 for p >> w);
* no uncertainty: the loop is exact, the error is the co-simulation's, first order in h
  (docs/convergence.md: fitted order 1.00 +/- 0.01);
* a constant Delta_chi is a constant on the right-hand side of the error dynamics: the
  integral state absorbs it (a0 int y = a3 Delta_chi) and y is left at the O(h) level.
  Without the integral (a0 = 0) it would leave y = a3 Delta_chi / a1 = 2 Delta_chi / p^2
  (0.16 m for Delta_chi = 2 m/s^2 at p = 5)."""
import math

import numpy as np
import pytest

from fltrack.studies.sweep import run_sweep
from fltrack.studies.sweep.maps import fit_power_law, read_table
from fltrack.studies.sweep.theory import mass_mismatch_bound

POLES = (4.0, 5.0, 6.0)


def _sweep(tmp_path_factory, name, scenario, axes, bounded=None):
    """Run the sweep of `scenario` (compiled set) over the grid axes {column: values}
    through run_sweep; returns its result table (every run bounded or converged)."""
    folder = tmp_path_factory.mktemp(name)
    path = folder / f"{name}.toml"
    text = f'scenario = "{scenario}"\nset = "compiled"\n' + "".join(
        f'[[axis]]\nname = "{k}"\nvalues = {list(v)}\n' for k, v in axes.items())
    path.write_text(text + (f"[metrics]\nbounded = {bounded}\n" if bounded else ""))
    run_sweep(path, folder / "out", workers=2)
    table = read_table(folder / "out")
    assert table.n > 0 and set(table["status"]) <= {"converged", "bounded"}, \
        list(zip(table["status"], table["reason"]))
    return table


@pytest.fixture(scope="module")
def mismatch(compiled_fmus, tmp_path_factory):
    """Case (iii) (M = 2 M0, I = 2 I0, Delta_chi, Delta_T), p = 4, 5, 6 at h = 10 and 5 ms."""
    return _sweep(tmp_path_factory, "mismatch", "case_iii",
                  {"experiment.step": (0.01, 0.005), "controller.pole": POLES}, bounded=1000.0)


@pytest.fixture(scope="module")
def nominal(compiled_fmus, tmp_path_factory):
    """Case (i) (nominal masses), Delta_chi = 0 or 2 m/s^2 along x, p = 4, 5, 6, h = 10 and 5 ms."""
    return _sweep(tmp_path_factory, "nominal", "case_i",
                  {"plant.dist_accel_world[1]": (0.0, 2.0), "experiment.step": (0.01, 0.005),
                   "controller.pole": POLES})


def _bound(table, metric="max_y_last", **where):
    m = np.ones(table.n, bool)
    for k, v in where.items():
        m &= table[{"h": "experiment.step", "p": "controller.pole",
                    "wind": "plant.dist_accel_world[1]"}[k]] == v
    assert m.sum() == 1, where
    return float(table[metric][m][0])


def test_bound_shrinks_as_the_pole_rises(mismatch):
    """Fixed mismatch (case iii), h = 10 ms: max ||y|| over the last 10 s falls strictly
    with p, each within 10 % of the pure-mass prediction (inertia mismatch and Delta_T add
    2-5 %: test_robustness.py), and by more than 3x from p = 4 to 6 (predicted 3.42x)."""
    b = [_bound(mismatch, h=0.01, p=p) for p in POLES]
    for p, v in zip(POLES, b):
        assert v == pytest.approx(mass_mismatch_bound(p, 2.0), rel=0.10), (p, v)
    assert b[0] > b[1] > b[2] and b[0] > 3.0 * b[2]


def test_zero_uncertainty_gives_the_o_h_level(nominal):
    """No mismatch, no disturbance: the error is the co-simulation's, first order in h, so
    halving h halves the bound: ratio 2 within 10 % (the O(h^2) remainder; measured
    1.96-1.98).  Its size: at most 0.25 h (measured 0.195 h at p = 4, 0.105 h at p = 5)."""
    for p in POLES:
        b1, b2 = _bound(nominal, wind=0.0, h=0.01, p=p), _bound(nominal, wind=0.0, h=0.005, p=p)
        assert b1 / b2 == pytest.approx(2.0, rel=0.10), (p, b1, b2)
        assert b1 <= 0.25 * 0.01 and b2 <= 0.25 * 0.005
    assert set(nominal["status"]) == {"converged"}


def test_constant_wind_alone_is_rejected(nominal):
    """Delta_chi = 2 m/s^2, nominal masses: the bound stays at the O(h) level (<= 0.25 h,
    halving with h as above) and differs from the undisturbed one by O(h) only (<= 0.01 h;
    measured 0.005 h) -- not the 2 Delta_chi / p^2 a loop without the integral would keep
    (0.25, 0.16, 0.11 m at p = 4, 5, 6: more than 50x the measured bounds, which are
    2.0e-3, 1.1e-3, 6.5e-4 m at h = 10 ms)."""
    for p in POLES:
        for h in (0.01, 0.005):
            b, b0 = _bound(nominal, wind=2.0, h=h, p=p), _bound(nominal, wind=0.0, h=h, p=p)
            assert b <= 0.25 * h and abs(b - b0) <= 0.01 * h, (p, h, b, b0)
            assert b < (2.0 * 2.0 / p ** 2) / 50.0
        assert _bound(nominal, wind=2.0, h=0.01, p=p) / _bound(nominal, wind=2.0, h=0.005, p=p) \
            == pytest.approx(2.0, rel=0.10)


def test_fitted_exponent_is_stable_under_step_halving(mismatch):
    """The exponent k of bound ~ p^k fitted over p = 4, 5, 6 changes by less than 0.04 when h
    halves.  Why 0.04: each bound moves with h by at most the co-simulation's deviation,
    C h with C = 2.44 m/s (docs/convergence.md, case iii), i.e. a relative 0.21, 0.44,
    0.77 % at h = 10 ms; the least-squares slope on x = ln p weighs them by
    |x_i - mean| / Sxx = 2.50, 0.20, 2.41, so k moves by at most 0.025 at h and 0.012 at
    h/2: 0.037 in all.  Both fits are steeper than the p^-3 limit (linear theory over
    p = 4..6: -3.03; measured -3.15 to -3.20)."""
    fits = {}
    for h in (0.01, 0.005):
        m = mismatch["experiment.step"] == h
        fits[h] = fit_power_law(mismatch["controller.pole"][m], mismatch["max_y_last"][m])
        assert fits[h]["n"] == 3 and -3.4 < fits[h]["exponent"] < -3.0, fits[h]
    assert abs(fits[0.01]["exponent"] - fits[0.005]["exponent"]) < 0.04, fits
    assert math.isfinite(fits[0.01]["stderr"])


@pytest.mark.parametrize("pole, ratio", [(5.0, 4.5), (2.0, 5.0), (5.0, 0.25)])
def test_outside_the_linear_band_the_error_grows_at_the_predicted_rate(run_scenario, compiled_fmus,
                                                                       pole, ratio):
    """Beyond the stable band 0.264 < M/M0 < 3.784 (the same for every p) the error's mode
    grows as e^(sigma t), sigma the largest real part of the roots of P_mu (0.0687, 0.0409,
    0.188 1/s here).  Case (ii) with M, f0 scaled, 120 s: the maxima of ||y|| over successive
    20 s windows grow by e^(20 sigma) per window (3.95, 2.27, 43) to within 15 % from the
    third window on (the first two hold the start and the exosystem's transient; the rest,
    the forced 1 rad/s response the mode rides on: measured within 4 %, 6 %, 7 %)."""
    from fltrack.studies.sweep.theory import growth_rate
    _, r = run_scenario("case_ii_compiled", h=0.01, stop=120.0,
                        overrides={"controller.pole": pole, "plant.M": ratio,
                                   "controller.f0": 1.5 * ratio})
    t = r.time
    ny = np.linalg.norm(r.vector("plant.o_world") - r.vector("exosystem.target_pos"), axis=1)
    w = np.array([ny[(t >= a) & (t < a + 20.0)].max() for a in range(0, 120, 20)])
    sigma = growth_rate(pole, ratio)
    assert sigma > 0.0
    for k in range(2, len(w) - 1):
        assert w[k + 1] / w[k] == pytest.approx(math.exp(20.0 * sigma), rel=0.15), (k, w)


def test_the_seed_29_monte_carlo_divergence_is_shown_as_diverged(compiled_fmus, tmp_path):
    """The shipped Monte Carlo of case (iii) drawn with 100 samples and seed 29 (the draw a
    tester found "all bounded" in the docs but not in the runs): its run 53 (M = 1.001 kg,
    the rest as drawn) loses the initial flip — the thrust reaches zero at 0.11 s, the
    feedback linearization's singularity.  Run through the sweep engine's worker (run_one,
    this process, the compiled set) with run 0 of the same draw, into a result table; the
    table says diverged with the reason, and the Monte-Carlo figure draws it as diverged
    (at the top, counted in the legend), not among the bounded.  The whole draw, through
    `fltrack sweep`: 99 bounded, 1 diverged (docs/robustness.md, section 6)."""
    import csv
    from fltrack.blocks import ROOT
    from fltrack.studies.sweep import maps
    from fltrack.studies.sweep.engine import context, run_one
    from fltrack.studies.sweep.runs import make_runs
    from fltrack.studies.sweep.spec import load_sweep
    from fltrack.studies.sweep.table import columns_of, row_values
    text = (ROOT / "scenarios/sweeps/monte_carlo_case_iii.toml").read_text()
    path = tmp_path / "monte_carlo_seed29.toml"
    path.write_text(text.replace("samples = 400", "samples = 100").replace("seed = 14", "seed = 29"))
    sweep = load_sweep(path)
    runs = make_runs(sweep)
    assert len(runs) == 100 and runs[53].values["plant.M"] == pytest.approx(1.001049, abs=1e-6)
    ctx = context(sweep)
    rows = [run_one(ctx, runs[k], reuse=False, csv_path=tmp_path / f"r{k}.csv") for k in (0, 53)]
    assert [r["status"] for r in rows] == ["bounded", "diverged"]
    assert rows[1]["reason"].startswith("singularity (the thrust reached zero")
    assert rows[1]["t_end"] == pytest.approx(0.11, abs=0.011)
    cols = columns_of(sweep)
    with open(tmp_path / "runs.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(row_values(cols, r))
    table = maps.read_table(tmp_path / "runs.csv")
    stats = {}
    fig = maps.monte_carlo_figure(table, ["plant.M"], sweep.window, stats)
    try:
        assert stats["counts"]["diverged"] == 1 and stats["left_out"] == 1
        drawn = {c.get_label().split(" ")[0]: c.get_offsets() for c in fig.axes[1].collections}
        assert drawn["diverged"][0, 0] == runs[53].values["plant.M"]
        assert drawn["diverged"][0, 1] == 3.0 * rows[0]["max_y_last"]
        assert list(drawn["bounded"][:, 0]) == [runs[0].values["plant.M"]]
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
