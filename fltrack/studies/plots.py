"""PNG plots of a vehicle's run, in the spirit of the paper's Figs. 1-4: the path (3D, or
planar for a planar vehicle), the tracking errors, the force and torque commands of the
vehicle (fltrack/ssp/vehicles.py)."""
from pathlib import Path

import numpy as np

from .results import Results, commands, find, planar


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


def plot_run(csv_path, out_dir, title=""):
    """Write path3d.png (a planar vehicle: path2d.png), errors.png and inputs.png; returns
    their paths."""
    plt = _mpl()
    r = Results(csv_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = r.time
    # the reference o_r is an optional exosystem output: without it the plots show the
    # vehicle and the target only (and say so in the legend)
    has_ref = bool(r.components_with("ref_pos"))
    o, target, ref = planar(r.vector(find(r, "o_world")), r.vector(find(r, "target_pos")),
                            r.vector(find(r, "ref_pos")) if has_ref else None)
    spatial = o.shape[1] == 3
    paths = []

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
    ax.set_title(title or ("3D path" if spatial else "planar path"))
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / ("path3d.png" if spatial else "path2d.png"))
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    _semilog_errors(ax, t, [np.linalg.norm(o - target, axis=1)]
                    + ([np.linalg.norm(o - ref, axis=1)] if has_ref else []),
                    [r"$\|y\| = \|o_A - (o_V + R_V b_V)\|$"]
                    + ([r"$\|o_A - o_r\|$"] if has_ref else []))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.legend()
    ax.set_title(title or "tracking errors")
    fig.tight_layout()
    paths.append(out_dir / "errors.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    found = commands(r)
    if found is None:
        raise KeyError(f"{r.path.name}: no vehicle's force and torque commands are recorded")
    vehicle, comp, force, torque = found
    units = vehicle.interfaces["controller"]
    unit = lambda cols: units.var(cols[0].split(".", 1)[1]).unit.replace(".", " ")  # noqa: E731
    f = np.stack([r[c] for c in force], axis=1) if force else None
    tau = np.stack([r[c] for c in torque], axis=1) if torque else np.zeros((len(t), 1))
    # one label per element of a vector group (tau_1, ...), none for a scalar
    sub = lambda cols, sym: [fr"${sym}_{k + 1}$" for k in range(len(cols))] if len(cols) > 1 else [None]  # noqa: E731
    # a short transient far above the rest (case iii: 1211 N m in the first 0.3 s, ~10 N m
    # after) gets its own panel at full scale; the whole-run panel keeps a linear axis
    # scaled to what follows it
    ts = settle_time(t, tau)
    after = tau[t >= ts]
    split = len(after) > 1 and ts < 0.5 * (t[-1] - t[0]) and np.abs(tau).max() > 4 * np.abs(after).max()
    fig, axes = plt.subplots(3 if split else 2, 1, figsize=(8, 8.5 if split else 6))
    a1, a2 = axes[0], axes[1]
    if f is not None:
        thrust = force == [f"{comp}.thrust"]
        for k, label in enumerate(sub(force, "f")):
            a1.plot(t, f[:, k], color="tab:red" if len(force) == 1 else None, label=label)
        a1.set_ylabel("thrust $f$ [N]" if thrust else f"{vehicle.force} [{unit(force)}]")
        if len(force) > 1:
            a1.legend(ncol=len(force), loc="upper right")
    a1.grid(True, alpha=0.3)
    for k, label in enumerate(sub(torque, r"\tau") if torque else []):
        a2.plot(t, tau[:, k], label=label)
    a2.set_ylabel(f"torque [{unit(torque)}]" if torque else "torque")
    a2.grid(True, alpha=0.3)
    if len(torque) > 1:
        a2.legend(ncol=len(torque), loc="upper right")
    a2.set_xlabel("time [s]")
    if split:
        m = 1.15 * np.abs(after).max()
        a2.set_ylim(-m, m)
        k = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
        a2.text(0.01, 0.04, f"off scale before t = {ts:.2g} s (peak {tau[k]:.4g} N m at "
                f"t = {t[k[0]]:.2g} s): see below", transform=a2.transAxes, fontsize=8)
        a3 = axes[2]
        w = t <= t[0] + 2.0 * (ts - t[0])
        for k, label in enumerate(sub(torque, r"\tau")):
            a3.plot(t[w], tau[w, k], marker=".", ms=3, label=label)
        a3.set_ylabel(f"torque [{unit(torque)}]")
        a3.set_xlabel(f"time [s] (the initial transient at full scale; recorded every "
                      f"{float(np.median(np.diff(t))):.3g} s)")
        a3.grid(True, alpha=0.3)
    a1.set_xlim(t[0], t[-1])
    a2.set_xlim(t[0], t[-1])
    a1.set_title(title or "control inputs")
    fig.tight_layout()
    paths.append(out_dir / "inputs.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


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
def agents_of(results):
    """[(agent, plant, exosystem, controller)] of a formation's results, in recorded order
    (the generator names them <agent>_plant etc.; the first is the leader)."""
    plants = [c.split(".", 1)[0] for c in results.columns if c.endswith(".o_world[1]")]
    out = []
    for p in plants:
        agent = p[: -len("_plant")] if p.endswith("_plant") else p
        out.append((agent, p, f"{agent}_exosystem", f"{agent}_controller"))
    return out


def formation_metrics(results):
    """Shape error, each agent's ||y||, minimum distance between vehicles, as arrays."""
    agents = agents_of(results)
    _, p0, e0, _ = agents[0]
    o = {a: results.vector(f"{p}.o_world") for a, p, _, _ in agents}
    d = o[agents[0][0]].shape[1]     # 2: a planar vehicle's formation (the exosystem's z = 0)
    b = {a: (results.vector(f"{e}.vs_offset") if f"{e}.vs_offset[1]" in results
             else np.zeros((len(results.time), 3))) for a, _, e, _ in agents}
    lead = agents[0][0]
    if f"{e0}.vs_R[1,1]" in results:
        R = np.stack([results[f"{e0}.vs_R[{i},{j}]"] for i in (1, 2, 3) for j in (1, 2, 3)],
                     axis=1).reshape(-1, 3, 3)
    else:
        R = np.broadcast_to(np.eye(3), (len(results.time), 3, 3))
    shape = np.zeros(len(results.time))
    for a, *_ in agents[1:]:
        want = np.einsum("nij,nj->ni", R, b[a] - b[lead])[:, :d]
        shape = np.maximum(shape, np.linalg.norm((o[a] - o[lead]) - want, axis=1))
    ys = {a: np.linalg.norm(o[a] - results.vector(f"{e}.target_pos")[:, :d], axis=1)
          for a, _, e, _ in agents}
    P = np.stack([o[a] for a, *_ in agents], axis=1)                # (n, agents, d)
    D = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=3)
    D[:, np.arange(len(agents)), np.arange(len(agents))] = np.inf
    return {"agents": [a for a, *_ in agents], "shape": shape, "y": ys,
            "min_distance": D.min(axis=(1, 2)), "positions": P,
            # the reference o_r: an optional exosystem output (None where not recorded)
            "reference": (results.vector(f"{e0}.ref_pos")[:, :d]
                          if f"{e0}.ref_pos[1]" in results else None)}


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
    anim.save(path, writer=PillowWriter(fps=fps), dpi=70)
    plt.close(fig)
    return path
