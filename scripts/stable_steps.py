"""The largest stable communication step per controller pole (docs/convergence.md, "The
largest stable step per pole"): for each case and pole, the Gauss-Seidel loop of the
in-process cores (the same equations as the FMUs) is run through the first 10 s, which
hold the initial flip, at h = 0.5, 1, ..., 5 ms, then every 1 ms, up to the first h that
fails; between that one and the last stable one, bisection to 0.1 ms.  (Stability is not
monotone in h -- case (iii), pole 5: stable at 50 ms, unstable 52-70 ms, stable again at
75 ms -- so a bisection over a wide bracket finds some boundary, not the first.)  Also how
the run at the first unstable h ends (a real zero crossing of the thrust, a stage
overshoot that survived the halvings, a divergence, ...).

    .venv/bin/python scripts/stable_steps.py [--cases case_i case_iii] [--poles 2 5 8]
"""
import argparse
import time

from fltrack.studies.convergence import flip_stable, largest_stable_step, run_cosim
from fltrack.studies.scenario import load_scenario, with_options


def why(scenario, h, horizon=10.0):
    import math
    stop = h * math.ceil(horizon / h - 1e-9)
    result, _ = run_cosim(scenario, h, "gauss-seidel", "core", stop=stop, output_interval=h)
    if result.error is None:
        return "completed"
    text = str(result.error)
    t = result.error.time if result.error.time is not None else result.time
    if "diverged" in text:
        how = f"diverged ({result.error.variable})"
    elif "an RK4 stage" in text:
        how = "stage overshoot after the halvings"
    elif "crossed zero" in text:
        how = "thrust crossed zero"
    elif "fell below f_min" in text:
        how = "thrust below f_min"
    else:
        how = text.splitlines()[0][:80]
    return f"{how}, t = {t:.3g} s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", nargs="+", default=["case_i", "case_iii"])
    ap.add_argument("--poles", nargs="+", type=float, default=[2, 3, 4, 5, 6, 8])
    ap.add_argument("--h-max", type=float, default=0.25)
    ap.add_argument("--resolution", type=float, default=1e-4)
    a = ap.parse_args()
    print("| case | pole [1/s] | largest stable h [ms] | first unstable h [ms] | how that run ends |")
    print("|---|---|---|---|---|")
    for case in a.cases:
        for pole in a.poles:
            sc = with_options(load_scenario(case), overrides={"controller.pole": pole})
            t0 = time.perf_counter()
            grid = [5e-4 * k for k in range(1, 11)] + [1e-3 * k for k in range(6, 1000)]
            ok = None
            for h in grid:
                if h > a.h_max or not flip_stable(sc, h, "gauss-seidel", "core"):
                    break
                ok = h
            if ok is None:
                print(f"| {case} | {pole:g} | < {grid[0] * 1e3:g} | | |", flush=True)
                continue
            if h > a.h_max:
                print(f"| {case} | {pole:g} | > {a.h_max * 1e3:g} | | |", flush=True)
                continue
            ok, bad = largest_stable_step(sc, "gauss-seidel", ok, h, "core", a.resolution)
            print(f"| {case} | {pole:g} | {ok * 1e3:.1f} | {bad * 1e3:.1f} | {why(sc, bad)} |"
                  f" <!-- {time.perf_counter() - t0:.0f} s -->", flush=True)

if __name__ == "__main__":
    main()
