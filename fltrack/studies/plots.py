"""PNG plots of a vehicle's run, in the spirit of the paper's Figs. 1-4: the path (3D, or
planar for a planar vehicle), the tracking errors, the force and torque commands of the
vehicle (fltrack/ssp/vehicles.py)."""
from pathlib import Path

import numpy as np

from .results import Results, agents_of, commands, find, formation_metrics, planar  # noqa: F401


def _mpl():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: matplotlib's pyplot on the Agg back end (no display needed), for the other plot modules
pyplot = _mpl


def log_limits(t, series, settle=0.05, decades=8.0):
    """(bottom, top) of a log axis for error norms: the top above the largest value, the
    bottom below the smallest value reached after the first `settle` fraction of the run
    (so an exact initial match, ||y(0)|| ~ 1e-16, does not stretch the axis over fifteen
    empty decades), and at most `decades` below the top."""
    t = np.asarray(t)
    late = t >= t[0] + settle * (t[-1] - t[0])
    vals = [np.asarray(v) for v in series]
    top = max(float(np.max(v)) for v in vals)
    if not top > 0.0 or not np.isfinite(top):
        return None
    floor = min((float(np.min(v[late & (v > 0)])) for v in vals if (late & (v > 0)).any()),
                default=top)
    bottom = max(floor / 3.0, top * 10.0 ** -decades)
    return bottom, top * 3.0


def _semilog_errors(ax, t, series, labels=None, **kw):
    """Error norms on a log axis limited by :func:`log_limits` (zeros drawn at the bottom)."""
    lim = log_limits(t, series)
    low = lim[0] if lim else 1e-16
    for k, v in enumerate(series):
        ax.semilogy(t, np.maximum(v, low * 1e-3), label=labels[k] if labels else None, **kw)
    if lim:
        ax.set_ylim(*lim)
    ax.grid(True, which="both", alpha=0.3)


def settle_time(t, x, fraction=0.1):
    """The time after which |x| stays below fraction x its largest value (the end of the
    initial transient), or t[0] if it never does before the end."""
    a = np.max(np.abs(x), axis=1) if np.ndim(x) == 2 else np.abs(x)
    over = np.nonzero(a > fraction * a.max())[0]
    return float(t[min(over[-1] + 1, len(t) - 1)]) if len(over) else float(t[0])


def run_title(name, scheme, overrides=None, width=95):
    """A run's plot title: the scenario, how it steps, and its overrides (--set values, a
    sweep point's axes), wrapped to lines of at most width characters."""
    import textwrap
    text = f"{name} ({scheme})"
    if overrides:
        show = lambda v: str(v).lower() if isinstance(v, bool) else repr(v) if isinstance(v, float) else str(v)  # noqa: E731
        text += "\n" + "\n".join(textwrap.wrap(
            "--set " + ", ".join(f"{k}={show(v)}" for k, v in overrides.items()), width))
    return text


def transient_window(t, series, fraction=0.1):
    """The length [s] of "the first seconds" a transient panel shows: twice the time ||y||
    takes to stay below fraction x its peak (:func:`settle_time`), at least 25 recorded rows,
    at most a tenth of the run (the transient of a bounded, not convergent, run such as case
    (iii) never settles below 10 %: then the tenth)."""
    span = float(t[-1] - t[0])
    dt = float(np.median(np.diff(t))) if len(t) > 1 else span
    ts = settle_time(t, series, fraction) - t[0]
    return min(0.1 * span, max(2.0 * ts, 25 * dt)) if span > 0 else 0.0


def recorded_note(t, step=None):
    """What a transient panel's title says about its points: the recorded rows (the
    output interval), and where that is coarser than the communication step, that the
    steps between are not shown."""
    oi = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    text = f"the recorded rows (every {oi:.3g} s)"
    if step and oi > step * (1 + 1e-6):
        k = int(round(oi / step))
        text += (f"; the step is {step:g} s: {k - 1} of every {k} steps not recorded"
                 if abs(k * step - oi) < 1e-6 * oi else
                 f"; coarser than the step {step:g} s: the steps between are not recorded")
    return text


def plot_run(csv_path, out_dir, title="", *, limits=None, step=None, notes=None):
    """Write path3d.png (a planar vehicle: path2d.png), errors.png, attitude.png (where the
    run records an attitude: fltrack.studies.attitude) and inputs.png; returns their paths.

    limits: the actuator limits {applied column: [lo, hi]} (saturation.actuator_limits:
    drawn as lines in inputs.png); step: the communication step [s] (the transient panels
    say when the output interval is coarser); notes: a list that gets a line for a plot not
    drawn (no attitude recorded)."""
    from .attitude import attitude_figure
    plt = _mpl()
    r = Results(csv_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    o = r.vector(find(r, "o_world"))
    target = planar(o, r.vector(find(r, "target_pos")))[1]
    window = transient_window(r.time, np.linalg.norm(o - target, axis=1))
    paths = []
    figures = [("path3d.png" if o.shape[1] == 3 else "path2d.png", lambda: path_figure(r, title)),
               ("errors.png", lambda: errors_figure(r, title, step, window)),
               ("attitude.png", lambda: attitude_figure(r, title, window,
                                                        recorded_note(r.time, step),
                                                        (commands(r) or [None])[0])),
               ("inputs.png", lambda: inputs_figure(r, title, limits, step))]
    for name, make in figures:
        fig = make()
        if fig is None:
            if notes is not None and o.shape[1] == 3:
                notes.append("attitude.png not drawn: no component records R[3,3] or "
                             "attitude_psi (add \"plant.R[3,3]\" ... to the scenario's "
                             "[record] variables)")
            continue
        paths.append(out_dir / name)
        # the title in the PNG's metadata too (a text chunk: what a reader can check)
        fig.savefig(paths[-1], dpi=120, metadata={"Title": title or name})
        plt.close(fig)
    return paths


def path_figure(r, title=""):
    """The path plot (3D, or a planar vehicle's x-y plane) of a run's Results."""
    plt = _mpl()
    t = r.time
    # the reference o_r is an optional exosystem output: without it the plots show the
    # vehicle and the target only (and say so in the legend)
    has_ref = bool(r.components_with("ref_pos"))
    o, target, ref = planar(r.vector(find(r, "o_world")), r.vector(find(r, "target_pos")),
                            r.vector(find(r, "ref_pos")) if has_ref else None)
    spatial = o.shape[1] == 3
    fig = plt.figure(figsize=(7, 6))
    # drawn in the order given (the reference last, on top: it often coincides with the target)
    ax = _path_axes(fig, spatial, computed_zorder=False)
    scale = max(float(np.ptp(np.vstack([o, target] + ([ref] if has_ref else [])),
                             axis=0).max()), 1e-12)
    gap_t = float(np.linalg.norm(target - ref, axis=1).max()) if has_ref else np.inf
    gap_o = float(np.linalg.norm(o - target, axis=1).max())
    ax.plot(*o.T, color="tab:blue", lw=2.2, alpha=0.75, label="vehicle $o_A$"
            + (f" (on the target within {gap_o:.2g} m)" if gap_o < 2e-3 * scale else ""))
    ax.plot(*target.T, color="tab:orange", lw=1.4, label="target $o_V + R_V b_V$"
            + (f" (= $o_r$ within {gap_t:.2g} m)" if gap_t < 2e-3 * scale else "")
            + ("" if has_ref else " (reference $o_r$ not recorded)"))
    if has_ref:
        ax.plot(*ref.T, color="k", ls=(0, (4, 3)), lw=0.9, label="reference $o_r$")
    ax.scatter(*o[0], color="tab:blue", edgecolor="k", marker="o", s=40,
               label=f"vehicle at t = {t[0]:g} s")
    ax.scatter(*o[-1], color="tab:blue", edgecolor="k", marker="s", s=40,
               label=f"vehicle at t = {t[-1]:g} s")
    if has_ref:
        ax.scatter(*ref[0], color="tab:red", marker="X", edgecolor="k", s=70,
                   label=f"reference at t = {t[0]:g} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if spatial:
        ax.set_zlabel("z [m]")
    ax.set_title(title or ("3D path" if spatial else "planar path"), fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def errors_figure(r, title="", step=None, window=None):
    """The errors plot: ||y|| (and ||o_A - o_r||) on a log axis over the run, the first
    `window` seconds' recorded rows marked in a panel of their own (its title says they are
    the recorded rows), and the error per axis, o_A - target, signed."""
    plt = _mpl()
    t = r.time
    has_ref = bool(r.components_with("ref_pos"))
    o, target, ref = planar(r.vector(find(r, "o_world")), r.vector(find(r, "target_pos")),
                            r.vector(find(r, "ref_pos")) if has_ref else None)
    e = o - target
    norms = [np.linalg.norm(e, axis=1)] + ([np.linalg.norm(o - ref, axis=1)] if has_ref else [])
    labels = [r"$\|y\| = \|o_A - (o_V + R_V b_V)\|$"] + ([r"$\|o_A - o_r\|$"] if has_ref else [])
    if window is None:
        window = transient_window(t, norms[0])
    fig = plt.figure(figsize=(10, 7.5))
    grid = fig.add_gridspec(2, 2, width_ratios=[3, 1.3])
    ax, inset, per = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, :])
    _semilog_errors(ax, t, norms, labels)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.set_xlim(t[0], t[-1])
    ax.legend(fontsize=8)
    ax.set_title(title or "tracking errors", fontsize=10)
    w = t <= t[0] + window
    _semilog_errors(inset, t[w], [v[w] for v in norms], marker=".", ms=4, lw=0.8)
    inset.set_title(f"first {t[w][-1] - t[0]:.3g} s: {recorded_note(t, step)}", fontsize=7,
                    wrap=True)
    inset.set_xlabel("time [s]")
    axis = "xyz"
    for k in range(e.shape[1]):
        per.plot(t, e[:, k], lw=1.0, label=f"$o_{axis[k]} - $target$_{axis[k]}$")
    # the signed error per axis on a symmetric log axis: linear up to the level the run
    # keeps over its second half, logarithmic above (the transient)
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    late = np.abs(e[half]) if half.any() else np.abs(e)
    top = float(np.nanmax(np.abs(e))) if np.isfinite(e).any() else 1.0
    thresh = max(float(np.nanmax(late)) if np.isfinite(late).any() else 0.0, top * 1e-6, 1e-12)
    if top > 10.0 * thresh:      # a transient far above the rest: symmetric log
        per.set_yscale("symlog", linthresh=thresh)
    per.axhline(0.0, color="k", lw=0.5)
    per.set_xlim(t[0], t[-1])
    per.grid(True, which="both", alpha=0.3)
    per.set_xlabel("time [s]")
    per.set_ylabel("error per axis [m]" + (f"\n(linear within ±{thresh:.2g} m)"
                                           if per.get_yscale() == "symlog" else ""))
    per.legend(ncol=e.shape[1], fontsize=8, loc="upper right")
    per.set_title("per axis: $o_A - (o_V + R_V b_V)$", fontsize=9, loc="left")
    fig.tight_layout()
    return fig


def inputs_figure(r, title="", limits=None, step=None):
    """The commands plot: force (thrust) and torque, commanded (solid) and, where the plant
    records them, applied (dashed), with the actuator limits (dotted lines, limits:
    {applied column: [lo, hi]}); a short transient far above the rest in a panel of its
    own, which says its points are the recorded rows (and, with step, what lies between:
    :func:`recorded_note`; a peak between two rows is not in the file)."""
    from .saturation import applied_columns
    plt = _mpl()
    t = r.time
    limits = limits or {}
    found = commands(r)
    if found is None:
        raise KeyError(f"{r.path.name}: no vehicle's force and torque commands are recorded")
    vehicle, comp, force, torque = found
    units = vehicle.interfaces["controller"]
    unit = lambda cols: units.var(cols[0].split(".", 1)[1]).unit.replace(".", " ")  # noqa: E731
    f = np.stack([r[c] for c in force], axis=1) if force else None
    tau = np.stack([r[c] for c in torque], axis=1) if torque else np.zeros((len(t), 1))
    f_app, tau_app = (applied_columns(r, force) if force else []), (applied_columns(r, torque) if torque else [])
    # one label per element of a vector group (tau_1, ...), none for a scalar
    sub = lambda cols, sym: [fr"${sym}_{k + 1}$" for k in range(len(cols))] if len(cols) > 1 else [None]  # noqa: E731
    # a short transient far above the rest (case iii: 1211 N m in the first 0.3 s, ~10 N m
    # after) gets its own panel at full scale; the whole-run panel keeps a linear axis
    # scaled to what follows it
    ts = settle_time(t, tau)
    after = tau[t >= ts]
    split = len(after) > 1 and ts < 0.5 * (t[-1] - t[0]) and np.abs(tau).max() > 4 * np.abs(after).max()
    fig, axes = plt.subplots(3 if split else 2, 1, figsize=(9, 9 if split else 6))
    a1, a2 = axes[0], axes[1]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if f is not None:
        thrust = force == [f"{comp}.thrust"]
        for k, label in enumerate(sub(force, "f")):
            c = "tab:red" if len(force) == 1 else colors[k % len(colors)]
            a1.plot(t, f[:, k], color=c, label=_commanded(label, f_app[k]))
            _applied(a1, r, t, f_app[k], c, label)
        a1.set_ylabel("thrust $f$ [N]" if thrust else f"{vehicle.force} [{unit(force)}]")
        _limit_view(a1, f, [r[c] for c in f_app if c], [limits[c] for c in f_app if c in limits],
                    t, unit(force))
        _limit_lines(a1, [(lab, limits.get(c), colors[k % len(colors)] if len(force) > 1
                           else "tab:red") for k, (lab, c) in enumerate(zip(sub(force, "f"), f_app))])
        if len(force) > 1 or any(f_app):
            a1.legend(ncol=min(len(force) * (2 if any(f_app) else 1), 4), loc="upper right",
                      fontsize=7, title=_at_limit_text(r, f_app, limits) or None,
                      title_fontsize=7)
    a1.grid(True, alpha=0.3)
    for k, label in enumerate(sub(torque, r"\tau") if torque else []):
        a2.plot(t, tau[:, k], color=colors[k % len(colors)], label=_commanded(label, tau_app[k]))
        _applied(a2, r, t, tau_app[k], colors[k % len(colors)], label)
    tau_lines = [(lab, limits.get(c), colors[k % len(colors)])
                 for k, (lab, c) in enumerate(zip(sub(torque, r"\tau"), tau_app))] if torque else []
    _limit_lines(a2, tau_lines)
    a2.set_ylabel(f"torque [{unit(torque)}]" if torque else "torque")
    a2.grid(True, alpha=0.3)
    if len(torque) > 1 or any(tau_app):
        a2.legend(ncol=min(len(torque) * (2 if any(tau_app) else 1), 4), loc="upper right",
                  fontsize=7, title=_at_limit_text(r, tau_app, limits) or None,
                  title_fontsize=7)
    a2.set_xlabel("time [s]")
    tau_limits = [limits[c] for c in tau_app if c in limits]
    if split:
        m = 1.15 * np.abs(after).max()
        m = max([m] + [1.1 * max(abs(lo), abs(hi)) for lo, hi in tau_limits])
        a2.set_ylim(-m, m)
        k = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
        a2.text(0.01, 0.04, f"commanded off scale before t = {ts:.2g} s (peak {tau[k]:.4g} N m "
                f"at t = {t[k[0]]:.2g} s): see below", transform=a2.transAxes, fontsize=8)
        a3 = axes[2]
        w = t <= t[0] + 2.0 * (ts - t[0])
        for k, label in enumerate(sub(torque, r"\tau")):
            a3.plot(t[w], tau[w, k], marker=".", ms=3, color=colors[k % len(colors)], label=label)
            if tau_app[k]:
                a3.plot(t[w], r[tau_app[k]][w], ls="--", lw=1.4, color=colors[k % len(colors)])
        if tau_limits:
            # the limits and the applied torques in the linear part, the commands' peaks above
            _limit_lines(a3, tau_lines, annotate=False)
            a3.set_yscale("symlog", linthresh=max(max(abs(lo), abs(hi)) for lo, hi in tau_limits),
                          linscale=3.0)
        a3.set_ylabel(f"torque [{unit(torque)}]" + ("\n(linear within the limits)"
                                                     if tau_limits else ""))
        a3.set_xlabel("time [s]")
        a3.set_title(f"the initial transient at full scale: {recorded_note(t, step)}",
                     fontsize=8)
        a3.grid(True, alpha=0.3)
    elif tau_limits:
        _limit_view(a2, tau, [r[c] for c in tau_app if c], tau_limits, t, unit(torque))
    a1.set_xlim(t[0], t[-1])
    a2.set_xlim(t[0], t[-1])
    a1.set_title(title or "control inputs", fontsize=10)
    fig.tight_layout()
    return fig


def _commanded(label, applied):
    """The legend label of a commanded line: "commanded" where an applied one is drawn."""
    if not applied:
        return label
    return f"{label} commanded" if label else "commanded"


def _applied(ax, r, t, column, color, label):
    """The applied command (dashed, on top), where the plant records it."""
    if column:
        ax.plot(t, r[column], color=color, ls="--", lw=1.4, zorder=3,
                label=f"{label} applied" if label else f"applied ({column})")


def _limit_lines(ax, lines, annotate=True):
    """Dotted horizontal lines (gid "limit") at the lower and upper limits of the applied
    commands, lines: [(label, [lo, hi] or None, colour)]; each distinct pair of limits gets
    one legend entry (annotate), naming the commands it bounds."""
    shared = {}
    for label, bounds, color in lines:
        if bounds is not None:
            shared.setdefault(tuple(bounds), []).append((label, color))
    for (lo, hi), who in shared.items():
        names = ", ".join(lab for lab, _ in who if lab)
        for v in (lo, hi):
            ax.axhline(v, color=who[0][1], ls=":", lw=1.2, alpha=0.9, gid="limit",
                       label=f"{names + ': ' if names else ''}limits {lo:.4g} .. {hi:.4g}"
                       if annotate and v == lo else None)


def _limit_view(ax, commanded, applied, bounds, t, unit):
    """Keep the limit lines in view; where the commanded value runs far beyond what acts
    (windup), scale the axis to the applied values and the limits and say so."""
    if not bounds:
        return
    lo = min([b[0] for b in bounds] + [float(np.nanmin(a)) for a in applied])
    hi = max([b[1] for b in bounds] + [float(np.nanmax(a)) for a in applied])
    pad = 0.15 * (hi - lo)
    cmax = float(np.nanmax(np.abs(commanded))) if np.isfinite(commanded).any() else np.inf
    if cmax > 4 * max(abs(lo), abs(hi)):
        ax.set_ylim(lo - pad, hi + pad)
        k = np.unravel_index(np.nanargmax(np.abs(commanded)), commanded.shape)
        ax.text(0.99, 0.04, f"commanded off scale (peak {commanded[k]:.4g} {unit} at t = "
                f"{t[k[0]]:.3g} s)", transform=ax.transAxes, fontsize=7, ha="right")
    else:
        y0, y1 = ax.get_ylim()
        ax.set_ylim(min(y0, lo - pad), max(y1, hi + pad))


def _at_limit_text(r, applied, limits):
    """"at a limit in N of M rows" of a panel's applied commands (those with limits)."""
    from .saturation import at_limit
    cols = [c for c in applied if c and c in limits]
    if not cols:
        return ""
    hit = np.zeros(len(r.time), bool)
    for c in cols:
        hit |= at_limit(r[c], limits[c])
    return f"applied at a limit in {int(hit.sum())} of {len(hit)} recorded rows"


def plot_convergence(table, path, title="", fits=None, reference="mono"):
    """Deviation from the reference against h, log-log, one line per algorithm; with fits
    ({algorithm: {"order", "C_fit", "fit_max_h"}}) the fitted C h^p as dashed lines."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    top = 1.5 * max((r["max_dev_o"] for rows in table.values() for r in rows if r["stable"]),
                    default=1.0)
    for k, (alg, rows) in enumerate(table.items()):
        hs = [r["h"] for r in rows if r["stable"]]
        dev = [r["max_dev_o"] for r in rows if r["stable"]]
        line, = ax.loglog(hs, dev, "o-", lw=3.0, ms=6, alpha=0.45, label=alg)
        bad = [r["h"] for r in rows if not r["stable"]]
        if bad:
            ax.scatter(bad, [top * (1.25 ** k)] * len(bad), marker="x", color=line.get_color(),
                       label=f"{alg}: unstable (diverged in the flip)")
        f = (fits or {}).get(alg)
        if f and np.isfinite(f.get("order", np.nan)):
            hf = np.array([h for h in hs if h <= f["fit_max_h"] + 1e-12])
            if len(hf) >= 2:
                ax.loglog(hf, f["C_fit"] * hf ** f["order"], "--", color=line.get_color(),
                          lw=1.4, zorder=4, label=f"{alg} fit: {f['C_fit']:.3g} h^{f['order']:.2f}")
    stable = [r["max_dev_o"] for rows in table.values() for r in rows if r["stable"]]
    if stable:
        hs = np.array(sorted({r["h"] for rows in table.values() for r in rows}))
        # a guide a factor 2 below the smallest deviation, apart from the data
        ax.loglog(hs, hs / hs[0] * min(stable) / 2.0, "k:", label="slope 1 (guide)")
    ax.set_xlabel("communication step h [s]")
    ax.set_ylabel(r"max $\|o_A^{cosim} - o_A^{%s}\|$ [m]" % reference)
    ax.grid(True, which="both", alpha=0.3)
    # beside the axes, never on a curve
    fig.set_size_inches(9.5, 4.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    ax.set_title(title or "co-simulation deviation")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ----------------------------------------------------------------- formations
def _path_axes(fig, spatial, **kw):
    """The axes of a path plot: 3D, or a planar vehicle's x-y plane (equal scales)."""
    if spatial:
        return fig.add_subplot(projection="3d", **kw)
    ax = fig.add_subplot()
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return ax


def _snapshot(ax, P, color, label=None):
    """The formation at one instant: followers' polygon and spokes to the leader."""
    ring = np.vstack([P[1:], P[1:2]])
    ax.plot(*ring.T, color=color, lw=1.0)
    for q in P[1:]:
        ax.plot(*np.stack([P[0], q]).T, color=color, lw=0.6, alpha=0.6)
    ax.scatter(*P.T, color=color, s=12, label=label)


def plot_formation(csv_path, out_dir, title="", gif=True, snapshots=(0.0, 2.0, 5.0, 10.0, 20.0, 40.0)):
    """Fig. 5 (3D paths with snapshots; a planar vehicle's formation: planar), Fig. 6 (shape
    and tracking errors), minimum distance, and an animated GIF.  Returns the paths
    written."""
    plt = _mpl()
    r = Results(csv_path)
    m = formation_metrics(r)
    t, P = r.time, m["positions"]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    fig = plt.figure(figsize=(8, 7))
    spatial = P.shape[2] == 3
    ax = _path_axes(fig, spatial, computed_zorder=False)   # drawn in this order
    for k, a in enumerate(m["agents"]):
        ax.plot(*P[:, k].T, lw=0.7, alpha=0.8,
                label="vehicle paths $o_{A,i}$ (a colour each)" if k == 0 else None)
    if m["reference"] is not None:
        ax.plot(*m["reference"].T, color="k", ls=(0, (4, 3)), lw=0.9,
                label="reference $o_r$ (on top)")
    cmap = plt.get_cmap("viridis")
    shown = [s for s in snapshots if s <= t[-1] + 1e-9]
    for j, s in enumerate(shown):
        i = int(np.argmin(np.abs(t - s)))
        _snapshot(ax, P[i], cmap(j / max(1, len(shown) - 1)), f"t = {t[i]:g} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if spatial:
        ax.set_zlabel("z [m]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title or "formation: paths and snapshots")
    fig.tight_layout()
    paths.append(out_dir / "formation_paths.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    _semilog_errors(a1, t, [m["shape"]], color="k")
    a1.set_ylabel("shape error [m]")
    _semilog_errors(a2, t, [m["y"][a] for a in m["agents"]], list(m["agents"]), lw=0.9)
    a2.set_ylabel(r"$\|y_i\|$ [m]")
    a2.set_xlabel("time [s]")
    a2.legend(ncol=4, fontsize=7)
    a1.set_title(title or "formation errors")
    fig.tight_layout()
    paths.append(out_dir / "formation_errors.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, m["min_distance"])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("min distance [m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(title or "closest pair of vehicles")
    fig.tight_layout()
    paths.append(out_dir / "formation_min_distance.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    if gif:
        paths.append(animate_formation(r, m, out_dir / "formation.gif", title))
    return paths


def animate_formation(r, m, path, title="", fps=10, every_s=0.25, trail_s=3.0):
    """An animated GIF of the formation arriving and flying the circle."""
    plt = _mpl()
    from matplotlib.animation import FuncAnimation, PillowWriter
    t, P = r.time, m["positions"]
    frames = [int(np.argmin(np.abs(t - s))) for s in np.arange(t[0], t[-1] + 1e-9, every_s)]
    d = P.shape[2]
    lo, hi = P.reshape(-1, d).min(axis=0), P.reshape(-1, d).max(axis=0)
    fig = plt.figure(figsize=(5.5, 5))
    ax = _path_axes(fig, d == 3)
    ref = m["reference"]

    def draw(i):
        ax.cla()
        if ref is not None:
            ax.plot(*ref.T, "k--", lw=0.5)
        j0 = int(np.searchsorted(t, t[i] - trail_s))
        for k in range(P.shape[1]):
            ax.plot(*P[j0:i + 1, k].T, lw=0.8)
        _snapshot(ax, P[i], "tab:red")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        if d == 3:
            ax.set_zlim(lo[2], hi[2])
        ax.set_title(f"{title} t = {t[i]:5.1f} s", fontsize=9)
        return []

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    from .console import phase    # the slowest output: said when it starts
    phase(f"  writing {Path(path).name}: {len(frames)} frames, ~0.45 s each (161 took 73 s on "
          "a loaded 2-core machine; fltrack run --no-gif skips it) ...")
    anim.save(path, writer=PillowWriter(fps=fps), dpi=70)
    plt.close(fig)
    return path
