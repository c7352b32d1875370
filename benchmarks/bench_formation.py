"""Benchmark: the 7-vehicle formation (scenario formation_nominal), 40 s at h = 10 ms,
through 21 FMU instances, against the same cores looped in-process.

Prints wall time, real-time factor and per-step cost of:
* the master over the 21 FMU instances,
* the same master over the 21 in-process cores,
* a lean Gauss-Seidel loop of the cores (the master's wiring, no master bookkeeping),
and the ratios, from interleaved repetitions in one process.

Usage: python benchmarks/bench_formation.py [--repeat N]
"""
import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench_paper_run import machine

STOP, H = 40.0, 0.01


def run_master(kind, out):
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario("formation_nominal")
    t0 = time.perf_counter()
    sim = CoSimulation(sc.system, sc.parameter_sets(), [], instances=kind)
    sim._load()
    load = time.perf_counter() - t0
    res = sim.run(sc.experiment, out)
    assert res.completed, res.error
    return load, res.wall_time


def lean_loop():
    """Gauss-Seidel over the cores with the checked wiring: gather, step, outputs."""
    from fltrack.master.monolithic import CoupledCores
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario("formation_nominal")
    cc = CoupledCores(sc.system, sc.parameter_sets())
    x0 = cc.x0.tolist()  # Python floats: numpy scalars would slow the pure-Python cores
    xs = [x0[s] for s in cc.slices]
    _, us0, ys = cc.evaluate(0.0, x0)
    us = [list(u) for u in us0]
    t0 = time.perf_counter()
    t = 0.0
    for k in range(int(round(STOP / H))):
        for i, core in enumerate(cc.cores):
            u = us[i]
            for pos, src, out in cc.links[i]:
                u[pos] = ys[src][out]
            xs[i] = core.step(t, H, xs[i], u)
            ys[i] = core.outputs(t + H, xs[i], u)
        t = (k + 1) * H
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from fltrack.build.fmi2 import build_all
    build_all()
    print(f"machine: {machine()}")
    print(f"7-vehicle formation (21 components), {STOP:g} s at h = {H:g} s, Gauss-Seidel; "
          f"{args.repeat} interleaved repetitions")
    fmu, core, lean, loads = [], [], [], []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeat):
            load, wall = run_master("fmu", Path(d) / "f.csv")
            fmu.append(wall)
            loads.append(load)
            core.append(run_master("core", Path(d) / "c.csv")[1])
            lean.append(lean_loop())
    steps = int(round(STOP / H))
    for label, v in (("through 21 FMU instances", fmu), ("same master, in-process cores", core),
                     ("lean loop of the cores", lean)):
        m = statistics.median(v)
        print(f"{label:32s} median {m:.2f} s (min {min(v):.2f})  real-time factor "
              f"{STOP / m:.1f}x  {m / steps * 1e3:.3f} ms/step")
    print(f"FMU load (21 instances of 3 FMUs): median {statistics.median(loads) * 1e3:.0f} ms")
    print(f"ratio FMUs / same master on cores: {statistics.median(fmu) / statistics.median(core):.2f}")
    print(f"ratio FMUs / lean loop:            {statistics.median(fmu) / statistics.median(lean):.2f}")


if __name__ == "__main__":
    main()
