"""Benchmark: model-exchange verification and the C plant, case (iii), 40 s.

Prints, from one process with interleaved repetitions (the machine is shared and noisy, so
ratios come from the same run):

* the coupled-ME run of case (iii) through the FMI 3.0 FMUs (DOP853, rtol = atol = 1e-10,
  output every 0.1 s), wall time with loading (the target: <= 10 s), solver steps and
  right-hand-side evaluations, microseconds per evaluation;
* the same with the independent C plant (FMI 2.0 ME) in place of the Python plant;
* the monolithic reference of the cores (same solver and tolerances) for comparison;
* the co-simulation of case (iii) at h = 10 ms with the pythonfmu plant and with the C plant
  (fmus/plant.fmu vs fmus/c_plant.fmu; all else equal), and their ratio;
* the whole `fltrack verify case_iii` (coupled ME, monolithic check, 10 co-simulations) as
  a fresh process, once.

Usage: python benchmarks/bench_verify.py [--repeat N] [--no-cli]
"""
import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_paper_run import machine

ROOT = Path(__file__).resolve().parent.parent


def me_run(name, out):
    from fltrack.master import MeExperiment, ModelExchange
    from fltrack.studies.scenario import load_scenario
    from fltrack.studies.verify import me_variant
    sc = load_scenario(name)
    t0 = time.perf_counter()
    me = ModelExchange(me_variant(sc.system), sc.parameter_sets(), [])
    res = me.run(MeExperiment(0.0, 40.0, 0.1, "DOP853", 1e-10, 1e-10), out)
    wall = time.perf_counter() - t0
    assert res.completed, res.error
    return wall, res.steps, res.stats["nfev"]


def mono_run():
    import numpy as np
    from fltrack.studies.convergence import POSITION
    from fltrack.master.monolithic import monolithic_solution
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario("case_iii")
    t0 = time.perf_counter()
    ref = monolithic_solution(sc.system, sc.parameter_sets(), POSITION, 0.0, 40.0, np.arange(0, 40.05, 0.1),
                    rtol=1e-10, atol=1e-10)
    return time.perf_counter() - t0, ref.nfev


def cosim(name, out):
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario, with_options
    sc = with_options(load_scenario(name), step=0.01)
    t0 = time.perf_counter()
    sim = CoSimulation(sc.system, sc.parameter_sets(), [])
    res = sim.run(sc.experiment, out)
    assert res.completed, res.error
    return time.perf_counter() - t0, res.wall_time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cli", action="store_true")
    args = ap.parse_args()
    from fltrack.build.fmi2 import build_all
    from fltrack.build.fmi3 import build_all3
    from fltrack.build.c_plant import build_c_plant
    build_all()
    build_all3()
    build_c_plant(ROOT / "fmus")
    print(f"machine: {machine()}")
    print("case (iii), 40 s; medians of", args.repeat, "interleaved repetitions\n")
    tmp = Path(tempfile.mkdtemp())
    rec = {k: [] for k in ("me_py", "me_c", "mono", "cs_py", "cs_c")}
    info = {}
    for _ in range(args.repeat):
        w, steps, nfev = me_run("case_iii", tmp / "me.csv")
        rec["me_py"].append(w)
        info["me_py"] = (steps, nfev)
        w, steps, nfev = me_run("case_iii_cplant", tmp / "mec.csv")
        rec["me_c"].append(w)
        info["me_c"] = (steps, nfev)
        w, nfev = mono_run()
        rec["mono"].append(w)
        info["mono"] = nfev
        rec["cs_py"].append(cosim("case_iii", tmp / "cs.csv")[0])
        rec["cs_c"].append(cosim("case_iii_cplant", tmp / "csc.csv")[0])
    med = {k: statistics.median(v) for k, v in rec.items()}
    spread = {k: f"{min(v):.2f}-{max(v):.2f}" for k, v in rec.items()}
    print("| what | median wall [s] | range [s] | solver steps | RHS evaluations | per evaluation [µs] |")
    print("|---|---|---|---|---|---|")
    for key, label in (("me_py", "coupled ME, FMI 3.0 FMUs (pythonfmu3)"),
                       ("me_c", "coupled ME, C plant (FMI 2.0) + FMI 3.0 exosystem, controller")):
        steps, nfev = info[key]
        print(f"| {label} | {med[key]:.2f} | {spread[key]} | {steps} | {nfev} | "
              f"{1e6 * med[key] / nfev:.0f} |")
    print(f"| monolithic reference of the cores | {med['mono']:.2f} | {spread['mono']} | - | "
          f"{info['mono']} | {1e6 * med['mono'] / info['mono']:.0f} |")
    print()
    print("| co-simulation h = 10 ms, Gauss-Seidel, with loading | median wall [s] | range [s] |")
    print("|---|---|---|")
    print(f"| pythonfmu plant (fmus/plant.fmu) | {med['cs_py']:.3f} | {spread['cs_py']} |")
    print(f"| C plant (fmus/c_plant.fmu) | {med['cs_c']:.3f} | {spread['cs_c']} |")
    print(f"\nratios: coupled ME / monolithic {med['me_py'] / med['mono']:.2f}; "
          f"C-plant ME / Python ME {med['me_c'] / med['me_py']:.2f}; "
          f"C-plant co-simulation / pythonfmu co-simulation {med['cs_c'] / med['cs_py']:.2f}")
    print(f"target: coupled-ME verification run <= 10 s: "
          f"{'met' if med['me_py'] <= 10.0 else 'NOT met'} ({med['me_py']:.2f} s)")
    if not args.no_cli:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "fltrack.cli", "verify", "case_iii", "--out",
                            str(tmp / "verify")], capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        print(f"\n`fltrack verify case_iii` (fresh process; ME, monolithic check, 2 x 5 "
              f"co-simulations): {wall:.1f} s, exit {r.returncode}")
        if r.returncode:
            print(r.stdout[-2000:], r.stderr[-2000:])


if __name__ == "__main__":
    main()
