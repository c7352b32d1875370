"""Benchmark: adaptive communication step (step doubling, rollback through FMU state)
against fixed steps of equal accuracy, case (iii), 40 s, through the FMUs.

For each tolerance: the adaptive run's wall time, accepted/rejected steps and deviation from
the monolithic reference (max ||o_A - o_A,ref|| on a 0.2 s grid); then the fixed step that
gives the same deviation (dev = C h, C measured here from a fixed 10 ms run), rounded down
to divide 0.2 s, run for its wall time and deviation.  Fixed steps above the flip's
stability limit (52 ms, docs/convergence.md) diverge: the table says so.

Usage: python benchmarks/bench_adaptive.py
"""
import math
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench_paper_run import machine

POS = ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]"]
GRID = 0.2


def main():
    from fltrack.build.fmi2 import build_all
    from fltrack.master import CoSimulation
    from fltrack.master.monolithic import monolithic_solution
    from fltrack.studies.results import Results
    from fltrack.studies.scenario import load_scenario
    build_all()
    sc = load_scenario("case_iii")
    grid = np.arange(0.0, 40.0 + 1e-9, GRID)
    ref = monolithic_solution(sc.system, sc.parameter_sets(), POS, 0.0, 40.0, grid, rtol=1e-11, atol=1e-11)
    o_ref = np.stack([ref.column(c) for c in POS], axis=1)

    def run(ex, path):
        sim = CoSimulation(sc.system, sc.parameter_sets(), [])
        res = sim.run(ex, path)
        if not res.completed:
            return res, math.nan
        o = Results(path).vector("plant.o_world")
        return res, float(np.linalg.norm(o - o_ref, axis=1).max())

    print(f"machine: {machine()}")
    print("case (iii), 40 s, Gauss-Seidel, through the FMUs; deviation = max |o_A - o_A,ref| on a 0.2 s grid")
    with tempfile.TemporaryDirectory() as d:
        res10, dev10 = run(replace(sc.experiment, step=0.01, output_interval=GRID), Path(d) / "f.csv")
        C = dev10 / 0.01
        print(f"fixed 10 ms: deviation {dev10:.4g} m, wall {res10.wall_time:.2f} s -> C = {C:.3f} m/s")
        print("| tolerance | adaptive: steps (rej.) | h range [ms] | deviation [m] | wall [s] "
              "| fixed h of equal accuracy [ms] | fixed: deviation [m] | wall [s] |")
        print("|---|---|---|---|---|---|---|---|")
        for tol in (0.1, 0.03, 0.01, 0.003):
            ex = replace(sc.experiment, adaptive=True, tolerance=tol, step=0.01,
                         output_interval=GRID, step_max=GRID)
            res, dev = run(ex, Path(d) / "a.csv")
            st = res.stats
            h_eq = dev / C
            h_fixed = GRID / math.ceil(GRID / h_eq - 1e-9)
            fres, fdev = run(replace(sc.experiment, step=h_fixed, output_interval=GRID),
                             Path(d) / "x.csv")
            fixed = (f"{fdev:.4g} | {fres.wall_time:.2f}" if fres.completed
                     else f"diverged at t = {fres.error.time:.3g} s | -")
            print(f"| {tol:g} | {st['accepted']} ({st['rejected'] + st['failed']}) | "
                  f"{st['h_min_used'] * 1e3:.2f}-{st['h_max_used'] * 1e3:.0f} | {dev:.4g} | "
                  f"{res.wall_time:.2f} | {h_fixed * 1e3:.2f} | {fixed} |")


if __name__ == "__main__":
    main()
