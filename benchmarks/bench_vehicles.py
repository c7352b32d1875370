"""Benchmark: the real-time factor of each vehicle class's nominal loop.

For every vehicle of the vehicle table (fltrack/ssp/vehicles.py, VEHICLES; each entry names
its nominal scenario), the scenario's whole run through fltrack's master over the Python
FMUs (instantiation and initialization excluded, the CSV recording included), interleaved
repetitions in one process, the median: wall time, real-time factor (simulated time / wall
time) and the cost per communication step.  A vehicle whose nominal scenario does not run
is reported with its error, not skipped.

Usage: python benchmarks/bench_vehicles.py [--repeat N] [--stop SECONDS]
"""
import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench_paper_run import machine


def run(name, stop, out):
    """(load time, wall time of the run, steps, simulated seconds) of scenario name."""
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario(name)
    ex = sc.experiment if stop is None else replace(sc.experiment, stop=stop)
    t0 = time.perf_counter()
    sim = CoSimulation(sc.system, sc.parameter_sets(), [], instances="fmu")
    sim._load()
    load = time.perf_counter() - t0
    res = sim.run(ex, out)
    if not res.completed:
        raise RuntimeError(str(res.error))
    return load, res.wall_time, res.steps, ex.stop - ex.start


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop", type=float, default=None,
                    help="end of each run [s] (default: the scenario's own)")
    args = ap.parse_args()
    from fltrack.ssp.vehicles import VEHICLES
    print(f"machine: {machine()}")
    print(f"nominal loop of every vehicle, Python FMUs through fltrack's master; "
          f"{args.repeat} interleaved repetitions, median")
    walls = {v: [] for v in VEHICLES}
    info, failed = {}, {}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeat):
            for name, v in VEHICLES.items():
                if name in failed:
                    continue
                try:
                    load, wall, steps, span = run(v.nominal, args.stop, Path(d) / f"{name}.csv")
                except Exception as exc:   # reported, and the other vehicles still run
                    failed[name] = f"{type(exc).__name__}: {exc}"
                    continue
                walls[name].append(wall)
                info[name] = (load, steps, span)
    print(f"{'vehicle':12s} {'scenario':22s} {'simulated':>9s} {'steps':>6s} {'median wall':>11s} "
          f"{'real-time factor':>16s} {'per step':>9s} {'load':>7s}")
    for name, v in VEHICLES.items():
        if name in failed:
            print(f"{name:12s} {v.nominal:22s} failed: {failed[name]}")
            continue
        load, steps, span = info[name]
        m = statistics.median(walls[name])
        print(f"{name:12s} {v.nominal:22s} {span:8.3g}s {steps:6d} {m:10.3f}s "
              f"{span / m:15.1f}x {1e3 * m / steps:7.3f}ms {1e3 * load:5.0f}ms")


if __name__ == "__main__":
    main()
