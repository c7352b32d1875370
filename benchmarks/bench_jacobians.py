"""Benchmark: the coupled-ME verification run of case (iii) with the FMUs' Jacobians against
scipy's finite differences, for Radau and BDF.

The system is case (iii) with the compiled plant and controller (fmus/compiled/, FMI 2.0 ME
with exact directional derivatives) and fltrack's Python exosystem (its FMI 3.0 ME twin,
no directional derivatives: its block of the chain rule by its own central differences),
integrated as coupled model exchange as `fltrack verify` does (40 s, rtol = atol = 1e-10,
output every 0.1 s).  For each method, the run with jacobian = "fmu" (the chain rule
through the connections, fltrack/master/jacobian.py) and jacobian = "fd" (scipy's own
finite differences of the whole coupled right-hand side), interleaved in one process
(the machine is shared and noisy, so the ratios come from the same run): wall time of the
run (loading excluded; a run that fails is reported with where and why), solver steps, Jacobian evaluations, LU decompositions, right-hand
sides, the component evaluations of the finite-difference blocks and the directional
derivative calls; then the ratio fd / fmu of the wall times and the largest difference of
the vehicle position between the two (and against DOP853, the reference `fltrack verify`
uses).

Usage: python benchmarks/bench_jacobians.py [--stop 40] [--rtol 1e-10] [--repeat 1]
"""
import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench_paper_run import machine

ROOT = Path(__file__).resolve().parent.parent


def run(toml, method, jacobian, stop, rtol, out):
    from fltrack.master import MeExperiment, ModelExchange
    from fltrack.studies.scenario import load_scenario
    from fltrack.studies.verify import me_variant
    sc = load_scenario(toml)
    me = ModelExchange(me_variant(sc.system), sc.parameter_sets(), [])
    t0 = time.perf_counter()
    res = me.run(MeExperiment(0.0, stop, 0.1, method, rtol, rtol, jacobian=jacobian), out)
    wall = time.perf_counter() - t0
    return wall, res


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=40.0)
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    import numpy as np
    from fltrack.studies.results import Results
    from fltrack.testing import compiled_scenario
    tmp = Path(tempfile.mkdtemp(prefix="bench-jac-"))
    toml = compiled_scenario(tmp / "scenario", "case_iii")
    print(f"machine: {machine()}")
    print(f"case (iii), compiled plant + controller, Python exosystem; coupled ME 0 .. "
          f"{args.stop:g} s, rtol = atol = {args.rtol:g}, {args.repeat} repetition(s), interleaved")
    walls, results = {}, {}
    cases = [(m, j) for m in ("Radau", "BDF") for j in ("fmu", "fd")]
    for rep in range(args.repeat):
        for m, j in cases:
            w, r = run(toml, m, j, args.stop, args.rtol, tmp / f"{m}_{j}.csv")
            walls.setdefault((m, j), []).append(w)
            results[(m, j)] = r
            state = "" if r.completed else f" FAILED at t = {r.time:g} s: {r.error}"
            print(f"  [{rep + 1}] {m:5s} jacobian={j:3s}: {w:7.2f} s{state}", file=sys.stderr,
                  flush=True)
    wd, dop = run(toml, "DOP853", "auto", args.stop, args.rtol, tmp / "dop.csv")
    assert dop.completed, dop.error
    o = {k: Results(r.csv_path).vector("plant.o_world") for k, r in results.items()}
    o_dop = Results(dop.csv_path).vector("plant.o_world")
    print("| method | jacobian | wall [s] | steps | Jacobians | LU | RHS | FD component evals |"
          " directional calls | max dev vs DOP853 [m] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (m, j), r in results.items():
        s = r.stats
        k = len(o[(m, j)])
        dev = f"{np.abs(o[(m, j)] - o_dop[:k]).max():.3g}" + ("" if r.completed else
                                                                 f" (to t = {r.time:g} s)")
        wall = f"{statistics.median(walls[(m, j)]):.2f}" + ("" if r.completed else " failed")
        print(f"| {m} | {j} | {wall} | {r.steps} | {s['njev']} | "
              f"{s['nlu']} | {s['nfev']} | {s['jacobian_fd_evaluations']} | "
              f"{s['jacobian_directional_calls']} | {dev} |")
    print(f"| DOP853 | - | {wd:.2f} | {dop.steps} | - | - | {dop.stats['nfev']} | - | - | 0 |")
    for m in ("Radau", "BDF"):
        a, b = results[(m, "fmu")], results[(m, "fd")]
        if not (a.completed and b.completed):
            print(f"{m}: no ratio: " + "; ".join(f"jacobian={j} failed at t = {r.time:g} s: "
                                                  f"{str(r.error).splitlines()[0]}"
                                                  for j, r in (("fmu", a), ("fd", b))
                                                  if not r.completed))
            continue
        ratio = statistics.median(walls[(m, "fd")]) / statistics.median(walls[(m, "fmu")])
        dev = np.abs(o[(m, "fmu")] - o[(m, "fd")]).max()
        print(f"{m}: wall fd / fmu = {ratio:.2f}; max |o(fmu) - o(fd)| = {dev:.3g} m")


if __name__ == "__main__":
    main()
