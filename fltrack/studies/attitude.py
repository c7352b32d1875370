"""The attitude of a vehicle's run, for display (attitude.png): the tilt (the angle between
the body z axis and the world vertical) and the heading from the recorded attitude R, the
rotation angle from the target attitude where the controller records its attitude error
function Psi, a planar vehicle's angle theta as recorded.

R stays on SO(3) everywhere else: the angles here are computed from recorded entries only
to be looked at (arctan2 / the arccos of a clipped entry), never fed back into a run."""
import numpy as np


def _component_with(results, name):
    """The first component recording the column <component>.<name>, or None."""
    return next((c for c in sorted({col.split(".", 1)[0] for col in results.columns
                                    if "." in col}) if f"{c}.{name}" in results), None)


def tilt_deg(R33, R13=None, R23=None):
    """The angle between the body z axis R e3 and the world vertical e3 [deg]: 0 upright,
    180 upside down.  With R13, R23 (the rest of R e3) as arctan2(|(R13, R23)|, R33),
    accurate near 0 and 180; R33 alone: arccos(R33 clipped to [-1, 1])."""
    R33 = np.asarray(R33, float)
    if R13 is None or R23 is None:
        return np.degrees(np.arccos(np.clip(R33, -1.0, 1.0)))
    return np.degrees(np.arctan2(np.hypot(R13, R23), R33))


def heading_deg(R11, R21):
    """The heading of the body x axis R e1 projected on the horizontal plane [deg],
    arctan2(R21, R11), unwrapped (continuous through +-180; undefined, and drawn as is, at
    the instants the body x axis is vertical)."""
    return np.degrees(np.unwrap(np.arctan2(R21, R11)))


def angle_from_psi_deg(psi):
    """The rotation angle between the attitude and the target attitude R_d [deg] from the
    attitude error function Psi = tr(I - R_d^T R) / 2 = 1 - cos(angle) in [0, 2]:
    2 arcsin(sqrt(Psi / 2)) (exact near 0, where arccos(1 - Psi) loses half the digits)."""
    return np.degrees(2.0 * np.arcsin(np.sqrt(np.clip(np.asarray(psi, float), 0.0, 2.0) / 2.0)))


def attitude_series(results, vehicle=None):
    """[(label, column(s) it is computed from, values in degrees)] of the attitude the run
    records; [] if it records none.  vehicle: the run's entry of the vehicle table
    (fltrack/ssp/vehicles.py; its plant's contract describes a planar theta)."""
    out = []
    c = _component_with(results, "R[3,3]")
    if c is not None:
        col = lambda i, j: results[f"{c}.R[{i},{j}]"] if f"{c}.R[{i},{j}]" in results else None  # noqa: E731
        out.append(("tilt: body z axis from the world vertical", f"{c}.R[3,3]",
                    tilt_deg(col(3, 3), col(1, 3), col(2, 3))))
        if col(1, 1) is not None and col(2, 1) is not None:
            out.append(("heading of the body x axis", f"{c}.R[1,1], R[2,1]",
                        heading_deg(col(1, 1), col(2, 1))))
    c = _component_with(results, "attitude_psi")
    if c is not None:
        out.append(("rotation angle from the target attitude $R_d$", f"{c}.attitude_psi",
                    angle_from_psi_deg(results[f"{c}.attitude_psi"])))
    c = _component_with(results, "theta")
    if c is not None:
        out.append((_theta_label(vehicle), f"{c}.theta", np.degrees(results[f"{c}.theta"])))
    return out


def _theta_label(vehicle):
    """A planar vehicle's theta as its plant's contract describes it."""
    if vehicle is not None:
        try:
            return f"{vehicle.name}: {vehicle.interfaces['plant'].var('theta').description}"
        except (KeyError, AttributeError):
            pass
    return "theta"


def attitude_figure(results, title="", window=None, note=None, vehicle=None):
    """The attitude plot (a matplotlib Figure: one row per recorded angle, the whole run on
    the left and the first `window` seconds' recorded rows, marked, on the right, its title
    ending in note: what the rows are, fltrack.studies.plots.recorded_note), or None if the
    run records no attitude (vehicle: as for :func:`attitude_series`)."""
    series = attitude_series(results, vehicle)
    if not series:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = results.time
    w = t <= (t[0] + window if window else t[-1])
    fig, axes = plt.subplots(len(series), 2, figsize=(10, 2.6 * len(series) + 0.8),
                             squeeze=False, gridspec_kw={"width_ratios": [3, 1.3]})
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    for (label, source, deg), (a, b) in zip(series, axes):
        a.plot(t, deg, color="tab:purple", label=source)
        b.plot(t[w], deg[w], color="tab:purple", marker=".", ms=4, lw=0.8)
        a.set_ylabel("angle [deg]")
        a.set_title(label, fontsize=9, loc="left")
        a.legend(loc="upper right", fontsize=7)
        for ax in (a, b):
            ax.grid(True, alpha=0.3)
        a.set_xlim(t[0], t[-1])
        b.set_title(f"first {t[w][-1] - t[0]:.3g} s: "
                    + (note or f"the recorded rows (every {dt:.3g} s)"), fontsize=7, wrap=True)
    axes[-1][0].set_xlabel("time [s]")
    axes[-1][1].set_xlabel("time [s]")
    fig.suptitle(title or "attitude", fontsize=10)
    fig.tight_layout()
    return fig
