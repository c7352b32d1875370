"""Benchmark: a sweep's native runs (issue 25, fltrack.toolchains.sweep_native) against the
master's, compiled case (iii), 40 s at h = 10 ms (4000 steps), the shipped Monte Carlo
(scenarios/sweeps/monte_carlo_case_iii.toml: mass, inertia, disturbances uniform).

1. One worker: the per-worker runner (fltrack.studies.sweep.engine.run_one) in this
   process, native and master interleaved run by run on the same samples (the master with
   its FMUs loaded once and reset between runs, as a sweep's worker has them): runs/s of
   wall time and per CPU second (what a core of its own gives: the honest figure on a
   shared machine), and their ratio.  For scale, the plain C host's whole process on one
   run (fmi2_host, writing its 801 rows) and its own stepping time.
2. Scaling: ``run_sweep(native=native_row)`` (what ``fltrack sweep`` runs) on a LocalCluster
   of 1 and of 2 process workers, --runs samples; rate = runs / the wall time of the runs
   (sweep.json session.runs_wall_s).
3. The 1,000-run Monte Carlo on 2 workers, native: the whole wall time of run_sweep
   (cluster start included); with --master-mc N also N runs of it through the master.

Prints the machine, the load average before and after each part, and the targets (>= 60
runs/s per worker, 1,000 runs <= 12 s on 2 workers, >= 1.8x from 1 to 2 workers: issue 25,
set on a quiet machine -- on a loaded one the ratios are the figures to read).

Usage: python benchmarks/bench_sweep_native.py [--part worker|scaling|mc|all] [--runs N]
       [--mc N] [--master-mc N]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
MC = ROOT / "scenarios" / "sweeps" / "monte_carlo_case_iii.toml"


def machine():
    from bench_paper_run import machine as m
    return m()


def load():
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def mc_file(tmp, samples):
    text = MC.read_text().replace("samples = 400", f"samples = {samples}")
    assert f"samples = {samples}" in text
    p = Path(tmp) / f"mc{samples}.toml"
    p.write_text(text)
    return p


def one_worker(n, tmp):
    """{"native"|"master": (runs/s wall, runs/s CPU, median s/run)} of n runs each,
    interleaved; asserts the rows equal."""
    from fltrack.studies.sweep import engine, load_sweep
    from fltrack.toolchains.sweep_native import native_row
    sw = load_sweep(mc_file(tmp, n))
    ctx_m = engine.context(sw)
    ctx_n = dict(ctx_m, native=native_row)
    engine.drop_cache()
    engine.run_one(ctx_m, sw.runs[0])        # the first loads: not measured
    engine.run_one(ctx_n, sw.runs[0])
    t = {"native": [], "master": []}
    c = {"native": [], "master": []}
    for run in sw.runs:
        rows = {}
        for name, ctx in (("native", ctx_n), ("master", ctx_m)):
            t0, c0 = time.perf_counter(), time.process_time()
            rows[name] = engine.run_one(ctx, run)
            t[name].append(time.perf_counter() - t0)
            c[name].append(time.process_time() - c0)
        a, b = ({k: v for k, v in r.items() if k not in ("wall_s", "worker")}
                for r in rows.values())
        assert a == b, (run.index, a, b)
    engine.drop_cache()
    return {k: (len(t[k]) / sum(t[k]), len(c[k]) / sum(c[k]), statistics.median(t[k]))
            for k in t}


def c_host_process(tmp):
    """(whole process s, stepping s) of the plain C host on one run of case_iii_compiled."""
    from fltrack.toolchains.c_host import compile_host, write_plan
    host = compile_host(Path(tmp) / "host")
    plan, _ = write_plan("case_iii_compiled", Path(tmp) / "host" / "plan.txt")
    whole, stepping = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        p = subprocess.run([str(host), str(plan), str(Path(tmp) / "host" / "c.csv")],
                           capture_output=True, text=True, check=True)
        whole.append(time.perf_counter() - t0)
        stepping.append(float(p.stderr.split(" rows, ")[1].split(" s stepping")[0]))
    return statistics.median(whole), statistics.median(stepping)


def sweep(n, workers, tmp, native=True):
    from fltrack.studies.sweep import run_sweep
    from fltrack.toolchains.sweep_native import native_row
    out = Path(tmp) / f"sweep_{n}_{workers}_{native}"
    c0, t0 = os.times(), time.perf_counter()
    info = run_sweep(mc_file(tmp, n), out, workers=workers, force=True, log=lambda line: None,
                     progress_every=1e9, native=native_row if native else None)
    wall, c1 = time.perf_counter() - t0, os.times()
    s = info["session"]
    # CPU seconds: the worker processes (children, reaped when the cluster closes: their
    # start included) and this one (the client and the scheduler of the LocalCluster)
    cpu = {"workers": c1.children_user + c1.children_system - c0.children_user
           - c0.children_system, "client": c1.user + c1.system - c0.user - c0.system}
    return s["runs"] / s["runs_wall_s"], s["cluster_start_s"], wall, info["counts"], cpu


def met(ok):
    return "met" if ok else "NOT met"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", default="all", choices=("worker", "scaling", "mc", "all"))
    ap.add_argument("--runs", type=int, default=40, help="runs per mode (worker), samples "
                                                         "x 10 (scaling)")
    ap.add_argument("--mc", type=int, default=1000, help="Monte-Carlo samples, native")
    ap.add_argument("--master-mc", type=int, default=0, help="Monte-Carlo samples through "
                                                             "the master (0: none)")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="fltrack-bench-native-")
    print(machine())
    print("before:", load())
    if a.part in ("worker", "all"):
        r = one_worker(a.runs, tmp)
        for k, (wall, cpu, med) in r.items():
            print(f"one worker, {k}: {wall:.1f} runs/s wall (median {1e3 * med:.1f} ms/run), "
                  f"{cpu:.1f} runs per CPU second"
                  + (f"  [target >= 60 runs/s: wall {met(wall >= 60)}, per CPU second "
                     f"{met(cpu >= 60)}]" if k == "native" else ""))
        print(f"native / master: {r['native'][0] / r['master'][0]:.2f}x wall, "
              f"{r['native'][1] / r['master'][1]:.2f}x per CPU second (rows equal)")
        whole, stepping = c_host_process(tmp)
        print(f"the C host's process on one run (801 rows written): {1e3 * whole:.1f} ms whole, "
              f"{1e3 * stepping:.1f} ms stepping; the native run: "
              f"{1e3 * r['native'][2]:.1f} ms (median, from run_one's call to its row)")
        print("after one worker:", load())
    if a.part in ("scaling", "all"):
        n = 10 * a.runs
        r1, s1, w1, _, cpu1 = sweep(n, 1, tmp)
        r2, s2, w2, _, cpu2 = sweep(n, 2, tmp)
        print(f"run_sweep native, {n} runs: 1 worker {r1:.1f} runs/s (cluster start {s1:.1f} s, "
              f"whole {w1:.1f} s), 2 workers {r2:.1f} runs/s (start {s2:.1f} s, whole "
              f"{w2:.1f} s): {r2 / r1:.2f}x wall  [target >= 1.8x: {met(r2 / r1 >= 1.8)}]")
        for k, cpu in ((1, cpu1), (2, cpu2)):
            print(f"  {k} worker(s): CPU {cpu['workers']:.1f} s in the workers, "
                  f"{cpu['client']:.1f} s in the client and scheduler: "
                  f"{1e3 * cpu['workers'] / n:.1f} + {1e3 * cpu['client'] / n:.1f} ms per run")
        # on cores of their own: 1 worker runs at 1 / w (the client on the other core),
        # 2 workers share the 2 cores with the client: 2 / (w + c)
        w, c = cpu2["workers"] / n, cpu2["client"] / n
        print(f"  from the CPU per run, on 2 free cores: 2 workers / 1 = 2 w / (w + c) = "
              f"{2 * w / (w + c):.2f}x (w, c: workers' and client's CPU per run, 2 workers)")
        print("after scaling:", load())
    if a.part in ("mc", "all"):
        rate, start, wall, counts, cpu = sweep(a.mc, 2, tmp)
        print(f"Monte Carlo, {a.mc} runs, native, 2 workers: {wall:.1f} s whole (cluster start "
              f"{start:.1f} s, {rate:.1f} runs/s), {json.dumps(counts)}  [target <= 12 s: "
              f"{met(wall <= 12)}]; CPU {cpu['workers']:.1f} s workers + {cpu['client']:.1f} s "
              f"client: on 2 free cores about {start + (cpu['workers'] + cpu['client']) / 2:.1f} s")
        if a.master_mc:
            rate_m, start_m, wall_m, counts_m, _ = sweep(a.master_mc, 2, tmp, native=False)
            print(f"Monte Carlo, {a.master_mc} runs, master, 2 workers: {wall_m:.1f} s whole "
                  f"(cluster start {start_m:.1f} s, {rate_m:.1f} runs/s), "
                  f"{json.dumps(counts_m)}; native / master rate {rate / rate_m:.2f}x")
        print("after Monte Carlo:", load())


if __name__ == "__main__":
    main()
