"""Benchmark: fltrack sweep (issue 14) on case (iii), 40 s at h = 10 ms (4000 steps).

1. Runs per second of one worker, FMU reuse (loaded once, fmi2Reset between runs) against
   reload (unpack, load, instantiate per run), compiled set and Python set: the per-worker
   runner itself (fltrack.studies.sweep.engine.run_one) in this process, the two modes
   interleaved run by run, each run a different controller pole (so every run is a new
   parameter set).
2. Scaling: the same sweep (--runs runs over the pole, compiled) through ``run_sweep`` on a
   LocalCluster of 1 and of 2 process workers; rate = runs / the wall time of the runs
   (sweep.json's session.runs_wall_s: from the cluster's start to the last row).
3. A 1,000-run Monte Carlo of case (iii), compiled set (mass ratio, inertia ratio and the
   three disturbance accelerations uniform), LocalCluster of 2 workers: the whole wall time
   of ``run_sweep`` (cluster start included).

Prints the machine, the load average before and after, the figures and the targets
(>= 6 runs/s per worker compiled, >= 1.8x from 1 to 2 workers, 1,000 runs < 5 min).

Usage: python benchmarks/bench_sweep.py [--part reuse|scaling|mc|all] [--runs N]
       [--python-runs N] [--mc N]
"""
import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def machine():
    from bench_paper_run import machine as m
    return m()


def load():
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _file(folder, name, text):
    p = Path(folder) / name
    p.write_text(text)
    return p


def reuse(fmu_set, n, tmp):
    """(reuse runs/s, reload runs/s, per-run medians) of n runs each, interleaved."""
    from fltrack.studies.sweep import engine, load_sweep
    f = _file(tmp, f"reuse_{fmu_set}.toml",
              f'scenario = "case_iii"\nset = "{fmu_set}"\n[[axis]]\nname = "controller.pole"\n'
              f'range = {{ start = 4.0, stop = 6.0, num = {n} }}\n')
    sw = load_sweep(f)
    ctx = engine.context(sw)
    engine.drop_cache()
    engine.run_one(ctx, sw.runs[0], reuse=True)      # the first load: not a reuse
    t_re, t_lo, c_re, c_lo = [], [], [], []
    for run in sw.runs:
        t0, c0 = time.perf_counter(), time.process_time()
        row = engine.run_one(ctx, run, reuse=True)
        t_re.append(time.perf_counter() - t0)
        c_re.append(time.process_time() - c0)
        assert row["status"] != "error", row["reason"]
        t0, c0 = time.perf_counter(), time.process_time()
        row2 = engine.run_one(ctx, run, reuse=False)
        t_lo.append(time.perf_counter() - t0)
        c_lo.append(time.process_time() - c0)
        assert row2["max_y_last"] == row["max_y_last"]
    engine.drop_cache()
    return (len(t_re) / sum(t_re), len(t_lo) / sum(t_lo), statistics.median(t_re),
            statistics.median(t_lo), len(c_re) / sum(c_re), len(c_lo) / sum(c_lo))


def sweep_rate(n, workers, tmp):
    from fltrack.studies.sweep import run_sweep
    f = _file(tmp, "scaling.toml",
              f'scenario = "case_iii"\nset = "compiled"\n[[axis]]\nname = "controller.pole"\n'
              f'range = {{ start = 4.0, stop = 6.0, num = {n} }}\n')
    out = Path(tmp) / f"scaling_{workers}"
    t0 = time.perf_counter()
    info = run_sweep(f, out, workers=workers, force=True, log=lambda line: None,
                     progress_every=1e9)
    wall = time.perf_counter() - t0
    s = info["session"]
    return s["runs"] / s["runs_wall_s"], s["cluster_start_s"], wall


def monte_carlo(n, tmp):
    from fltrack.studies.sweep import run_sweep
    f = _file(tmp, "mc.toml", f'''scenario = "case_iii"
set = "compiled"
[sweep]
samples = {n}
seed = 1
[[axis]]
name = "mass_ratio"
scale = ["plant.M"]
distribution = "uniform"
low = 0.5
high = 1.5
[[axis]]
name = "inertia_ratio"
scale = ["plant.I[1,1]", "plant.I[2,2]", "plant.I[3,3]"]
distribution = "uniform"
low = 0.5
high = 1.5
[[axis]]
name = "dist_x"
set = ["plant.dist_accel_world[1]"]
distribution = "uniform"
low = -2.0
high = 2.0
[[axis]]
name = "dist_y"
set = ["plant.dist_accel_world[2]"]
distribution = "uniform"
low = -2.0
high = 2.0
[[axis]]
name = "dist_z"
set = ["plant.dist_accel_world[3]"]
distribution = "uniform"
low = -2.0
high = 2.0
''')
    out = Path(tmp) / "mc"
    t0 = time.perf_counter()
    info = run_sweep(f, out, workers=2, force=True, log=lambda line: None, progress_every=1e9)
    wall = time.perf_counter() - t0
    return wall, info


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", default="all", choices=("reuse", "scaling", "mc", "all"),
                    help="which measurement")
    ap.add_argument("--runs", type=int, default=40, help="compiled runs per mode / per sweep")
    ap.add_argument("--python-runs", type=int, default=4, help="Python-set runs per mode")
    ap.add_argument("--mc", type=int, default=1000, help="Monte-Carlo samples")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="fltrack-bench-sweep-")
    print(machine())
    print("before:", load())
    if a.part in ("reuse", "all"):
        for fmu_set, n in (("compiled", a.runs), ("python", a.python_runs)):
            r, lo, mr, ml, cr, cl = reuse(fmu_set, n, tmp)
            print(f"one worker, {fmu_set} set, {n} runs each: reuse {r:.2f} runs/s "
                  f"(median {1e3 * mr:.0f} ms/run), reload {lo:.2f} runs/s (median "
                  f"{1e3 * ml:.0f} ms/run): reuse/reload {r / lo:.2f}x; per CPU second "
                  f"(what a core of its own gives): reuse {cr:.2f}, reload {cl:.2f} runs"
                  + ("  [target >= 6 runs/s: " + ("met" if r >= 6 else "NOT met") + "]"
                     if fmu_set == "compiled" else ""))
        print("after reuse:", load())
    if a.part in ("scaling", "all"):
        r1, s1, w1 = sweep_rate(a.runs * 5, 1, tmp)
        r2, s2, w2 = sweep_rate(a.runs * 5, 2, tmp)
        print(f"run_sweep, {a.runs * 5} runs, compiled: 1 worker {r1:.2f} runs/s (cluster start "
              f"{s1:.1f} s, whole {w1:.1f} s), 2 workers {r2:.2f} runs/s (start {s2:.1f} s, "
              f"whole {w2:.1f} s): {r2 / r1:.2f}x  [target >= 1.8x: "
              + ("met" if r2 / r1 >= 1.8 else "NOT met") + "]")
        print("after scaling:", load())
    if a.part in ("mc", "all"):
        wall, info = monte_carlo(a.mc, tmp)
        print(f"Monte Carlo, {a.mc} runs, compiled, 2 workers: {wall:.1f} s whole "
              f"(cluster start {info['session']['cluster_start_s']:.1f} s), "
              f"{json.dumps(info['counts'])}  [target < 300 s: "
              + ("met" if wall < 300 else "NOT met") + "]")
        print("after Monte Carlo:", load())


if __name__ == "__main__":
    main()
