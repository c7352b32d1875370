"""Theorem 1 maps from a sweep's result table (runs.csv / runs.parquet), numpy and csv only.

:func:`write_maps` draws the PNGs that the swept axes of the table allow, and maps.json
with the numbers behind them (fitted exponents, boundaries):

* ``pole_bound.png``: max ||y|| and max ||o_A - o_r|| over the last window against the
  pole p, log-log, one line per setting of the other axes, the exponent fitted by least
  squares on the runs of status ``bounded`` (with its standard error) in the legend;
* ``mass_ratio_bound.png``: the same bounds against the mass ratio;
* ``divergence_pole_step.png``, ``divergence_mass_pole.png``: the status of every run in
  (p, h) and in (mass ratio, p), with the boundary between the runs that stayed bounded
  and those that diverged;
* ``region_of_attraction.png``: the status over initial attitude angle x initial offset
  (one panel per pole when the pole is swept too);
* ``monte_carlo.png``: for random axes, the distribution of the bound and the bound
  against each random quantity.

The table's columns are the sweep engine's (fltrack.studies.sweep.table): ``run``,
``key``, one column per swept quantity, then ``status`` (converged | bounded | diverged |
error), ``reason``, ``max_y_last`` [m], ``max_track_last`` [m], ``peak_thrust`` [N],
``peak_torque`` [N m], ``t_end`` [s], ``wall_s``, ``worker``.  Reading the table and the
numbers behind the maps (fits, boundaries, the columns' roles) are map_data.py."""
import json
import math
from pathlib import Path

import numpy as np

# the data side, re-exported (the names users and tests import here)
from .map_data import (LABELS, POLE, RESULT_COLUMNS, STATUSES, STAYED, STEP, MapError,  # noqa: F401
                       Table, as_array, boundary, fit_power_law, label, limit, read_table,
                       roles, spec_kinds)

#: every file write_maps may write (one it does not write this time is removed: no map of
#: an earlier table is left beside the new ones)
MAP_FILES = ("pole_bound.png", "mass_ratio_bound.png", "divergence_pole_step.png",
             "divergence_mass_pole.png", "region_of_attraction.png", "monte_carlo.png",
             "maps.json")
STYLE = {"converged": ("tab:green", "o"), "bounded": ("tab:blue", "s"),
         "diverged": ("tab:red", "X"), "error": ("0.4", "^")}
BOUNDS = (("max_y_last", r"max $\|y\|$", "o-"), ("max_track_last", r"max $\|o_A - o_r\|$", "s--"))


# ------------------------------------------------------------------------ drawing
def _pyplot():
    from ..plots import pyplot
    return pyplot()


def _log_axis(values):
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return len(v) > 2 and v.min() > 0 and v.max() / v.min() >= 4.0


def _others(table, used):
    """The swept axes besides `used` that take more than one value in the table."""
    return [a for a in table.axes if a not in used and len(table.values(a)) > 1]


def _groups(table, keys, most=8):
    """[(label, mask)] for each combination of the keys' values present (at most `most`:
    beyond that, the combinations are not told apart)."""
    if not keys:
        return [("", np.ones(table.n, bool))]
    combos = sorted(set(zip(*(table[k].tolist() for k in keys))))
    if len(combos) > most:
        return [(f"all {len(combos)} settings of {', '.join(keys)}", np.ones(table.n, bool))]
    out = []
    for combo in combos:
        mask = np.ones(table.n, bool)
        for k, v in zip(keys, combo):
            mask &= table[k] == v
        out.append((", ".join(f"{_short(k)} = {_fmt(v)}" for k, v in zip(keys, combo)), mask))
    return out


def _group_values(table, mask, keys):
    """The values the keys take on the rows of mask (one value each: a group of _groups)."""
    return [table[k][mask][0] if mask.any() else None for k in keys]


def _short(name):
    """A legend's name of an axis.  "mass_ratio" scales the scenario's plant.M (case (iii)'s
    is 2 M0 already): it is a scale of M, not M/M0."""
    return {POLE: "p", STEP: "h", "mass_ratio": "M scale"}.get(name, name)


def _fmt(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


def _window(spec, table):
    """The metrics window [s] (the spec's, else sweep.json's file text beside the table)."""
    for obj in (spec, getattr(spec, "metrics", None)):
        w = getattr(obj, "window", None) if obj is not None else None
        if isinstance(w, (int, float)):
            return float(w)
    if table.path is not None and (table.path.parent / "sweep.json").is_file():
        import tomllib
        try:
            info = json.loads((table.path.parent / "sweep.json").read_text())
            if isinstance(info.get("window"), (int, float)):
                return float(info["window"])
            text = info.get("text") or ""
            w = tomllib.loads(text).get("metrics", {}).get("window")
            return float(w) if w is not None else None
        except (ValueError, AttributeError, tomllib.TOMLDecodeError):
            return None
    return None


def _theory(spec, table, r):
    """pred(pole, mass_ratio) -> the pure-mass-mismatch bound [m] (theory.py), or None when
    the sweep's scenario is not that case: the built-in reference (27), repeated poles, and
    the only swept quantities the pole, the step and a mass-ratio scale of plant.M."""
    base = getattr(spec, "base", None) or {}
    need = ("exosystem.reference", "exosystem.ref_radius", "exosystem.ref_rate", "plant.M",
            "controller.M0", "controller.pole")
    if not all(k in base for k in need) or base["exosystem.reference"] not in (1, 1.0) \
            or base.get("controller.use_coefficients") in (True, 1, 1.0):
        return None
    known = {r.get("pole"), r.get("step"), r.get("mass_ratio")} - {None}
    if set(table.axes) - known or r.get("random"):
        return None
    scales_mass = any(a.name == r.get("mass_ratio") and "plant.M" in a.targets
                      and not any(t.startswith("plant.I") for t in a.targets)
                      for a in getattr(spec, "axes", ()))
    if r.get("mass_ratio") and not scales_mass:
        return None
    from .theory import mass_mismatch_bound
    m0 = base["plant.M"] / base["controller.M0"]

    def pred(pole=None, ratio=1.0):
        pole = base["controller.pole"] if pole is None else pole
        return mass_mismatch_bound(pole, m0 * ratio, base["exosystem.ref_radius"],
                                   base["exosystem.ref_rate"])
    return pred


def _bound_plot(table, xname, path, window, fits_out, log_x=True, pred=None):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 5.0))
    x = table[xname]
    groups = _groups(table, _others(table, [xname]), most=10)
    metrics = BOUNDS if len(groups) <= 3 else BOUNDS[:1]   # many lines: max ||y|| only
    colors = plt.get_cmap("tab10")
    status = table["status"]
    ymax, conv_labelled = 0.0, False
    for g, (glabel, mask) in enumerate(groups):
        col = colors(g % 10)
        for metric, mlabel, style in metrics:
            if metric not in table:
                continue
            y = table[metric]
            keep = mask & np.isin(status, STAYED) & np.isfinite(y) & (y > 0)
            order = np.argsort(x[keep])
            if not keep.any():
                continue
            ymax = max(ymax, float(y[keep].max()))
            # the power law is the pole's (Theorem 1); the bound against the mass ratio
            # passes through its minimum at the nominal mass: no single exponent
            fit = (fit_power_law(x[keep & (status == "bounded")], y[keep & (status == "bounded")])
                   if xname == POLE else None)
            text = f"{mlabel}" + (f" ({glabel})" if glabel else "")
            if fit:
                se = "" if not np.isfinite(fit["stderr"]) else f" ± {fit['stderr']:.2f}"
                text += f": fit $\\propto$ {xname_symbol(xname)}$^{{{fit['exponent']:.2f}{se}}}$ " \
                        f"({fit['n']} bounded runs)"
                fits_out.append({"x": xname, "metric": metric, "group": glabel, **fit})
            ax.plot(x[keep][order], y[keep][order], style, color=col, ms=5, lw=1.3,
                    alpha=0.9 if metric == "max_y_last" else 0.6, label=text)
            if fit and log_x:
                xf = np.geomspace(x[keep].min(), x[keep].max(), 50)
                ax.plot(xf, fit["C"] * xf ** fit["exponent"], ":", color=col, lw=1.0)
        conv = mask & (status == "converged")
        if conv.any():
            ax.scatter(x[conv], table["max_y_last"][conv], facecolor="none", edgecolor=col,
                       s=70, zorder=5, label=None if conv_labelled else "converged (not in a fit)")
            conv_labelled = True
        if pred is not None:
            xs = np.array(sorted(set(x[mask].tolist())))
            xf = np.geomspace(xs.min(), xs.max(), 60) if log_x else np.linspace(xs.min(), xs.max(), 60)
            fixed = dict(zip(_others(table, [xname]), _group_values(table, mask, _others(table, [xname]))))
            role = "pole" if xname == POLE else "ratio"
            other = {"pole": fixed.get(POLE), "ratio": fixed.get("mass_ratio", 1.0)}
            yf = [pred(**{**other, role: v}) for v in xf]
            ax.plot(xf, yf, "--", color="0.3" if len(groups) == 1 else col, lw=1.0, zorder=2,
                    label="linear theory, pure mass mismatch" + (f" ({glabel})" if glabel else ""))
            fits_out.append({"x": xname, "metric": "theory", "group": glabel,
                             "points": [[float(v), pred(**{**other, role: float(v)})] for v in xs]})
    bad = np.isin(status, ("diverged", "error"))
    if bad.any():
        top = 2.0 * ymax if ymax > 0 else 1.0
        for st in ("diverged", "error"):
            m = status == st
            if m.any():
                c, mk = STYLE[st]
                ax.scatter(x[m], np.full(m.sum(), top), marker=mk, color=c, s=60, zorder=6,
                           label=f"{st} ({m.sum()} runs, drawn at the top)")
    _scale(ax.xaxis, ax.set_xscale, table.values(xname), log_x)
    ax.set_yscale("log")
    ax.set_xlabel(label(xname))
    w = f"{window:g} s" if window else "window"
    ax.set_ylabel(f"max over the last {w} [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"ultimate bound against {_short(xname)} ({table.n} runs)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7.5, borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def xname_symbol(name):
    return {POLE: "$p$", "mass_ratio": "(M scale)"}.get(name, name).replace("$", "")


def _edges(v, log):
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] * 0.8, v[0] * 1.25]) if log else np.array([v[0] - 0.5, v[0] + 0.5])
    w = np.log(v) if log else v
    mid = (w[1:] + w[:-1]) / 2.0
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _status_panel(ax, table, xname, yname, title, along):
    """Status of each run at (x, y): the grid's cells coloured (worst status of the runs in a
    cell), the boundary drawn between neighbouring cells of which one stayed bounded and the
    other did not; returns the boundary along the axis `along` (one row per value of the
    other axis: :func:`boundary`)."""
    from matplotlib.colors import ListedColormap
    status = table["status"]
    xs, ys = table.values(xname), table.values(yname)
    lx, ly = _log_axis(xs), _log_axis(ys)
    # values neither evenly nor geometrically spaced (0, 1, 2, 5, ..., 200): one cell each
    ix, iy = _uneven(xs, lx), _uneven(ys, ly)
    x = np.searchsorted(xs, table[xname]).astype(float) if ix else table[xname]
    y = np.searchsorted(ys, table[yname]).astype(float) if iy else table[yname]
    xv, yv = (list(map(float, range(len(xs)))) if ix else xs), (list(map(float, range(len(ys)))) if iy else ys)
    rank = {s: k for k, s in enumerate(STATUSES)}
    Z = np.full((len(ys), len(xs)), np.nan)
    for i, b in enumerate(yv):
        for j, a in enumerate(xv):
            m = (x == a) & (y == b)
            if m.any():
                Z[i, j] = max(rank.get(s, 3) for s in status[m])
    cmap = ListedColormap([STYLE[s][0] for s in STATUSES])
    xe, ye = _edges(xv, lx and not ix), _edges(yv, ly and not iy)
    ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap=cmap, vmin=-0.5, vmax=3.5, alpha=0.35,
                  shading="flat")
    for st in STATUSES:
        m = status == st
        if m.any():
            c, mk = STYLE[st]
            ax.scatter(x[m], y[m], color=c, marker=mk, s=28, edgecolor="k", linewidths=0.4,
                       label=f"{st} ({m.sum()})", zorder=4)
    # a cell stayed if its worst run did; error cells (rank 3) and empty ones draw no edge
    good = np.where(np.isnan(Z) | (Z == 3), np.nan, (Z <= 1).astype(float))
    drawn = False
    for i in range(len(ys)):
        for j in range(len(xs)):
            for di, dj in ((0, 1), (1, 0)):
                if i + di < len(ys) and j + dj < len(xs):
                    a, b = good[i, j], good[i + di, j + dj]
                    if np.isfinite(a) and np.isfinite(b) and a != b:
                        if dj:
                            ax.plot([xe[j + 1]] * 2, [ye[i], ye[i + 1]], color="k", lw=2.2, zorder=5)
                        else:
                            ax.plot([xe[j], xe[j + 1]], [ye[i + 1]] * 2, color="k", lw=2.2, zorder=5)
                        drawn = True
    if drawn:
        ax.plot([], [], color="k", lw=2.2, label="boundary: stayed bounded | diverged")
    ok = np.isin(status, STAYED)
    keep = status != "error"
    tx, ty = table[xname], table[yname]
    rows = (boundary(tx[keep], ty[keep], ok[keep]) if along == "x"
            else boundary(ty[keep], tx[keep], ok[keep]))
    _scale(ax.xaxis, ax.set_xscale, xs, lx, index=ix)
    _scale(ax.yaxis, ax.set_yscale, ys, ly, index=iy)
    ax.set_xlabel(label(xname))
    ax.set_ylabel(label(yname))
    ax.set_title(title, fontsize=10)
    return rows


def _uneven(values, log):
    """True for values a linear or log axis would crowd (a zero among 1 .. 200)."""
    if log or len(values) < 3 or not all(isinstance(v, float) for v in values):
        return False
    gaps = np.diff(values)
    return float(gaps.max()) > 3.0 * float(gaps.min())


def _scale(axis, set_scale, values, log, index=False):
    """Log or linear; few values: a tick at each, written plainly (no 3 x 10^0); index: the
    values drawn at 0, 1, 2, ... (evenly, each its cell), labelled with the values."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator
    if index:
        axis.set_major_locator(FixedLocator(range(len(values))))
        axis.set_major_formatter(FuncFormatter(
            lambda v, _: f"{values[int(round(v))]:g}" if 0 <= round(v) < len(values) else ""))
        axis.set_minor_locator(NullLocator())
        return
    if log:
        set_scale("log")
    if all(isinstance(v, float) for v in values):
        every = max(1, math.ceil(len(values) / 10))
        axis.set_major_locator(FixedLocator(values[::every]))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_locator(NullLocator())


def _mid(a, b, log):
    return math.sqrt(a * b) if log and a > 0 and b > 0 else (a + b) / 2.0


def _status_map(table, xname, yname, path, title, boundaries_out, along="x", panel_axis=None,
                marks=()):
    plt = _pyplot()
    panels = [("", np.ones(table.n, bool))]
    if panel_axis:
        panels = _groups(table, [panel_axis], most=6)
    else:
        rest = _others(table, [xname, yname])
        if rest:
            title += f" (a cell: the worst over {', '.join(rest)})"
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n + 2.6, 4.8), squeeze=False,
                             sharex=True, sharey=True)
    for ax, (plabel, mask) in zip(axes[0], panels):
        rows = _status_panel(ax, table.select(mask), xname, yname, plabel or title, along)
        for k, (xv, text) in enumerate(marks):
            ax.axvline(xv, color="tab:purple", ls="--", lw=1.4, zorder=6,
                       label=text if k == 0 else None)
        across, per = (xname, yname) if along == "x" else (yname, xname)
        boundaries_out.append({"along": across, "per": per, "panel": plabel,
                               "rows": [{per: r["y"], "transitions": [list(t) for t in r["transitions"]]}
                                        for r in rows]})
    handles, labels = [], []
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            key = lab.split(" (")[0]
            if key not in [lb.split(" (")[0] for lb in labels]:
                handles.append(h)
                labels.append(lab if n == 1 else key)
    room = 2.6 / fig.get_figwidth()          # the legend's share of the width, at the right
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.0 - room, 0.9), fontsize=8)
    if n > 1:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1.0 - room, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _correlations(table, names, ok):
    """{axis: correlation of log(bound) with it over the runs ok} (None: a constant)."""
    out = {}
    for n in names:
        x, y = table[n][ok], np.log(table["max_y_last"][ok])
        out[n] = float(np.corrcoef(x, y)[0, 1]) if len(x) > 2 and np.ptp(x) and np.ptp(y) else None
    return out


def _monte_carlo(table, names, path, window, stats_out):
    fig = monte_carlo_figure(table, names, window, stats_out)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def monte_carlo_figure(table, names, window, stats_out):
    """The distribution of the bound over the runs that stayed bounded, and the bound
    against the random quantities; the runs that diverged or failed are counted in every
    title and drawn as such (a row of markers above the bounded range, at no bound: their
    window was cut short, so their max ||y|| is no bound), never among the bounded."""
    plt = _pyplot()
    status = table["status"]
    y = table["max_y_last"]
    ok = np.isin(status, STAYED) & np.isfinite(y) & (y > 0)
    bad = {st: status == st for st in ("diverged", "error")}
    counts = {s: int(np.count_nonzero(status == s)) for s in STATUSES}
    left_out = table.n - int(ok.sum())
    corr = _correlations(table, names, ok)
    names = sorted(names, key=lambda n: -abs(corr[n] or 0.0))[:5]   # the most telling first
    cols = min(3, 1 + len(names))
    nrow = math.ceil((1 + len(names)) / cols)
    fig, grid = plt.subplots(nrow, cols, figsize=(4.6 * cols, 3.9 * nrow), squeeze=False)
    panels = list(grid.flat)
    for extra in panels[1 + len(names):]:
        extra.set_visible(False)
    ax = panels[0]
    if ok.any():
        bins = np.geomspace(y[ok].min(), y[ok].max() * 1.0001, 30) if y[ok].max() > y[ok].min() else 10
        ax.hist(y[ok], bins=bins, color="tab:blue", alpha=0.7)
        if isinstance(bins, np.ndarray):
            ax.set_xscale("log")
        q = np.percentile(y[ok], [50, 95, 100])
        for v, ls in zip(q, ("-", "--", ":")):
            ax.axvline(v, color="k", ls=ls, lw=1.0)
        stats_out.update({"median": float(q[0]), "p95": float(q[1]), "max": float(q[2])})
    stats_out.update({"runs": table.n, "counts": counts,
                      # the statistics above are over these runs only (converged + bounded)
                      "statistics_over": int(ok.sum()), "left_out": left_out,
                      "correlation_log_bound": corr})
    w = f"{window:g} s" if window else "window"
    ax.set_xlabel(fr"max $\|y\|$ over the last {w} [m]")
    ax.set_ylabel("runs")
    ax.set_title("; ".join(f"{k} {v}" for k, v in counts.items() if v) +
                 f"\nover the {int(ok.sum())} that stayed bounded"
                 + (f" ({left_out} left out)" if left_out else "")
                 + ": median -, 95 % --, max :", fontsize=9)
    top = 3.0 * float(y[ok].max()) if ok.any() else 1.0
    for a, name in zip(panels[1:], names):
        for st in STAYED:
            m = (status == st) & ok
            if m.any():
                c, mk = STYLE[st]
                a.scatter(table[name][m], y[m], color=c, marker=mk, s=10, alpha=0.6,
                          label=f"{st} ({int(m.sum())})")
        for st, m in bad.items():
            if m.any():
                c, mk = STYLE[st]
                a.scatter(table[name][m], np.full(int(m.sum()), top), color=c, marker=mk,
                          s=40, zorder=5, label=f"{st} ({int(m.sum())}, drawn at the top: no bound)")
        a.set_yscale("log")
        a.set_xlabel(label(name))
        a.set_ylabel(r"max $\|y\|$ [m]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"Monte Carlo: {table.n} runs (the bound against the random quantities that "
                 "correlate most with it)", fontsize=11)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------- the entry
def recorded_spec(folder):
    """The parsed sweep file of the sweep that wrote folder (sweep.json's sweep_file, if it
    still holds the recorded text), or None: the maps then go by the column names alone."""
    from ...master import MasterError
    meta = Path(folder) / "sweep.json"
    try:
        info = json.loads(meta.read_text())
        path = Path(info["sweep_file"])
        if path.read_text() != info.get("text"):
            return None
        from .spec import load_sweep
        return load_sweep(path)
    except (OSError, ValueError, KeyError, TypeError, MasterError):   # SweepError: a MasterError
        return None


def write_maps(table, out_dir, spec=None) -> list[Path]:
    """Write the maps the table's swept axes allow into out_dir; returns their paths
    (maps.json last: the fits, boundaries and Monte-Carlo figures).  table: a Table, a
    result file, or a sweep's folder; spec: the parsed sweep file (for the axes' kinds and
    the metrics window), optional."""
    if not isinstance(table, Table):
        table = read_table(table)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if table.n == 0:
        for name in MAP_FILES:
            (out / name).unlink(missing_ok=True)
        return []
    r = roles(table, spec)
    window = _window(spec, table)
    info = {"table": table.where, "runs": table.n, "window_s": window, "roles": r,
            "fits": [], "boundaries": [], "monte_carlo": {}}
    paths = []

    def multi(name):
        return name in r and len(table.values(r[name])) > 1

    starts = multi("attitude") or multi("offset")   # bounds over starts: the ROA map says it
    pred = _theory(spec, table, r)
    if multi("pole") and not starts:
        paths.append(_bound_plot(table, r["pole"], out / "pole_bound.png", window, info["fits"],
                                 pred=pred))
    if multi("mass_ratio") and not starts:
        paths.append(_bound_plot(table, r["mass_ratio"], out / "mass_ratio_bound.png", window,
                                 info["fits"], log_x=_log_axis(table.values(r["mass_ratio"])),
                                 pred=pred))
    if multi("pole") and multi("step"):
        paths.append(_status_map(table, r["pole"], r["step"], out / "divergence_pole_step.png",
                                 "status in (p, h)", info["boundaries"]))
    if multi("mass_ratio") and multi("pole"):
        marks = ()
        if pred is not None:   # the linear loop's stable band, the same for every p
            from .theory import stable_mass_ratios
            m0 = spec.base["plant.M"] / spec.base["controller.M0"]
            band = [v / m0 for v in stable_mass_ratios()]
            info["linear_stable_mass_ratios"] = band
            marks = [(v, "linear theory: Hurwitz between (any p)") for v in band]
        paths.append(_status_map(table, r["mass_ratio"], r["pole"], out / "divergence_mass_pole.png",
                                 "status in (mass ratio, p)", info["boundaries"], marks=marks))
    if multi("attitude") and multi("offset"):
        panel = r["pole"] if multi("pole") and len(table.values(r["pole"])) <= 6 else None
        paths.append(_status_map(table, r["attitude"], r["offset"], out / "region_of_attraction.png",
                                 "region of attraction: which starts stay bounded",
                                 info["boundaries"], along="y", panel_axis=panel))
    if r["random"]:
        paths.append(_monte_carlo(table, r["random"], out / "monte_carlo.png", window,
                                  info["monte_carlo"]))
    from ..output import write_text
    write_text(out / "maps.json", json.dumps(info, indent=2, default=_json) + "\n")
    paths.append(out / "maps.json")
    for name in set(MAP_FILES) - {p.name for p in paths}:
        (out / name).unlink(missing_ok=True)
    return paths


def _json(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v))

