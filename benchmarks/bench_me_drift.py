"""Benchmark: how far R leaves SO(3) when the plant runs as Model Exchange, and whether a
constraint-stabilising term would keep it closer.

In Model Exchange the host's solver integrates R as nine unconstrained states, so R drifts
off SO(3) by the solver's error.  Prints, on the plant's reference experiment (upside down,
thrust 3 + sin t N, sinusoidal torques, constant disturbances; fltrack.build.ref_results), 10 s:

1. fmpy's own ME driver (CVode) on fmus/fmi3/plant.fmu, with the plain input table, at
   several relative tolerances: the largest orthonormality_error output (max |R^T R - I|);
2. the model core's derivatives integrated by scipy (RK45, DOP853, BDF) at rtol 1e-5 and
   1e-8, atol 1e-8, as written (eq. 2: dR/dt = R Omega^) and with the stabilising term
   dR/dt = R Omega^ - (k/2) R (R^T R - I) for k = 1, 10, 100 1/s (zero on SO(3); off it,
   d/dt (R^T R - I) = [R^T R - I, Omega^] - k (R^T R - I) + O(|R^T R - I|^2), so the
   deviation decays at rate k): the largest deviation over 101 output points and the number
   of right-hand-side evaluations.  The inputs are linearly interpolated from the table.

Part 2 is what decided against adding the term to the plant core (docs/fmi3.md).

Usage: python benchmarks/bench_me_drift.py   (needs `fltrack build` for part 1)
"""
import time
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from bench_paper_run import machine

ROOT = Path(__file__).resolve().parent.parent


def experiment():
    from fltrack.master.instances import core_for
    from fltrack.build.ref_results import EXPERIMENTS, input_table
    ex = EXPERIMENTS["plant"]
    names, table = input_table("plant")
    cls = core_for("plant")
    iface = cls.interface
    p = {n: iface.var(n).start for n in iface.parameters}
    p.update(ex["parameters"])
    return ex, names, table, cls(p), iface


def cvode_drift(ex, table, rtol):
    from fmpy import simulate_fmu
    with redirect_stdout(StringIO()):
        res = simulate_fmu(str(ROOT / "fmus" / "fmi3" / "plant.fmu"), fmi_type="ModelExchange",
                           start_time=ex["start"], stop_time=ex["stop"],
                           output_interval=ex["step"], relative_tolerance=rtol,
                           start_values=dict(ex["parameters"]), input=table,
                           output=["orthonormality_error"])
    return float(np.max(res["orthonormality_error"]))


def scipy_drift(core, iface, names, table, method, rtol, k):
    from fltrack.geometry import orthonormality_error
    u0 = [iface.var(n).start for n in iface.inputs]
    idx = [iface.inputs.index(n) for n in names]
    tt = np.asarray(table["time"], float)
    cols = [np.asarray(table[n], float) for n in names]
    eye = np.eye(3)

    def rhs(t, x):
        u = list(u0)
        for i, c in zip(idx, cols):
            u[i] = float(np.interp(t, tt, c))
        d = core.derivatives(t, list(x), u)
        if k:
            R = np.reshape(x[:9], (3, 3))
            d[:9] = (np.reshape(d[:9], (3, 3)) - 0.5 * k * R @ (R.T @ R - eye)).ravel().tolist()
        return d

    sol = solve_ivp(rhs, (0.0, 10.0), core.initial_state(), method=method, rtol=rtol, atol=1e-8,
                    t_eval=np.linspace(0.0, 10.0, 101))
    assert sol.success, sol.message
    drift = max(orthonormality_error(sol.y[:9, j].tolist()) for j in range(sol.y.shape[1]))
    return drift, sol.nfev


def main():
    print(f"machine: {machine()}")
    ex, names, table, core, iface = experiment()
    print("\n1. fmpy simulate_fmu, ModelExchange (CVode), fmus/fmi3/plant.fmu, plain table, 10 s")
    print("| rtol | max orthonormality_error |\n|---|---|")
    for rtol in (1e-4, 1e-5, 1e-6, 1e-8, 1e-10):
        t0 = time.perf_counter()
        d = cvode_drift(ex, table, rtol)
        print(f"| {rtol:g} | {d:.2g} |   ({time.perf_counter() - t0:.2f} s)")
    print("\n2. scipy on the core, atol 1e-8: max |R^T R - I| (right-hand-side evaluations)")
    ks = (0, 1, 10, 100)
    print("| method | rtol | " + " | ".join("as written" if k == 0 else f"k = {k}" for k in ks)
          + " |\n|---|---|" + "---|" * len(ks))
    for method in ("RK45", "DOP853", "BDF"):
        for rtol in (1e-5, 1e-8):
            cells = []
            for k in ks:
                d, n = scipy_drift(core, iface, names, table, method, rtol, k)
                cells.append(f"{d:.2g} ({n})")
            print(f"| {method} | {rtol:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
