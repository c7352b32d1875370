"""Actuator limits: the numbers and the figure that compare runs with and without
anti-windup (docs/actuators.md).

    python -m fltrack.studies.limits results/case_iii_limited results/case_iii_limited_aw \\
        --out docs/figures/case_iii_limited.png

reads each run's results.csv (which records ``plant.thrust_applied``,
``plant.torque_applied_body[i]`` and ``plant.R[3,3]``, as the case_iii_limited scenarios
do), prints the numbers of docs/actuators.md and draws ||y|| and the commanded and applied
thrust of every run.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from .results import Results, find

#: ||y|| below this for good counts as recovered (docs/actuators.md)
RECOVERED = 0.1


def tracking_error(r: Results, notes=None):
    """y(t): the controller's output y where recorded, else o_world - target_pos from the
    plant's and the exosystem's outputs (y is an optional diagnostics output of the
    controller; the definition, y = o_A - (o_V + R_V b_V), is the same)."""
    if "controller.y[1]" in r:
        return r.vector("controller.y")
    if notes is not None:
        notes.append("y computed as plant.o_world - exosystem.target_pos (the controller "
                     "records no y)")
    return r.vector(find(r, "o_world")) - r.vector(find(r, "target_pos"))


def applied(r: Results, notes=None):
    """The applied thrust and torques (n x 4): the plant's where recorded, else the commands
    -- a plant without the optional actuator_limits outputs runs with the extension inert
    (fltrack.master.optional), and an inert limit applies what is commanded."""
    cmd = np.column_stack([r["controller.thrust"]]
                          + [r[f"controller.torque_body[{i}]"] for i in (1, 2, 3)])
    if "plant.thrust_applied" not in r:
        if notes is not None:
            notes.append("applied thrust and torque taken as the commands (the plant records "
                         "no thrust_applied: its actuator_limits extension is absent, so inert)")
        return cmd
    return np.column_stack([r["plant.thrust_applied"]]
                           + [r[f"plant.torque_applied_body[{i}]"] for i in (1, 2, 3)])


def limit_numbers(r: Results) -> dict:
    """Peak ||y|| (and when), max ||y|| over the last 10 s, the recovery time (the last
    time ||y|| >= RECOVERED m), the last time a command was clipped, the end of the flip
    (the first time R[3,3] > 0), the peak thrust command and what acted."""
    t = r.time
    notes = []
    ny = np.linalg.norm(tracking_error(r, notes), axis=1)
    cmd = np.column_stack([r["controller.thrust"]]
                          + [r[f"controller.torque_body[{i}]"] for i in (1, 2, 3)])
    act = applied(r, notes)
    clipped = np.any(cmd != act, axis=1)
    up = r["plant.R[3,3]"] > 0.0
    big = ny >= RECOVERED
    return {"peak_norm_y": float(ny.max()), "peak_at": float(t[ny.argmax()]),
            "max_norm_y_last_10s": float(ny[t >= t[-1] - 10.0].max()),
            "recovered_at": float(t[big].max()) if big.any() else float(t[0]),
            "recovered": bool(not big[-1]),
            "last_clipped": float(t[clipped].max()) if clipped.any() else None,
            "clipped_fraction": float(clipped.mean()),
            "upright_at": float(t[up.argmax()]) if up.any() else None,
            "peak_thrust_command": float(np.abs(cmd[:, 0]).max()),
            "peak_thrust_applied": float(act[:, 0].max()), **({"notes": notes} if notes else {})}


def plot_limits(runs: dict, out):
    """||y|| (log) and thrust, commanded and applied, of each run {label: Results}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, r in runs.items():
        line, = ax1.semilogy(r.time, np.linalg.norm(tracking_error(r), axis=1),
                             label=label)
        ax2.semilogy(r.time, np.maximum(np.abs(r["controller.thrust"]), 1e-3), "--",
                     color=line.get_color(), label=f"{label}: command f")
        ax2.semilogy(r.time, applied(r)[:, 0], color=line.get_color(),
                     label=f"{label}: applied")
    ax1.set_ylabel("‖y‖ [m]")
    ax1.legend()
    ax1.grid(True, which="both", alpha=0.3)
    ax2.set_ylabel("thrust [N]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m fltrack.studies.limits",
                                 description="numbers and figure of runs with actuator limits")
    ap.add_argument("runs", nargs="+", help="run folders (results.csv inside)")
    ap.add_argument("--out", help="the figure (PNG)")
    args = ap.parse_args(argv)
    runs = {}
    for folder in args.runs:
        path = Path(folder) / "results.csv"
        if not path.is_file():
            print(f"error: {path} does not exist (run the scenario first)", file=sys.stderr)
            return 2
        try:
            runs[Path(folder).name] = r = Results(path)
            numbers = limit_numbers(r)
        except KeyError as exc:
            print(f"error: {path}: {exc.args[0]}", file=sys.stderr)
            return 2
        print(Path(folder).name, ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in numbers.items()))
    if args.out:
        plot_limits(runs, args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
