"""Benchmark (issue 25, item 4): one table, side by side in one run, of every way fltrack's
case (iii) can step -- 40 s at h = 10 ms (4000 steps), the scenario's rows every 50 ms --
with each one's ratio to the native loop.

Rows (the compiled set, fmus/compiled/, unless named):

* fltrack's master (CoSimulation.run: instantiation to freeing, Result.wall_time), compiled
  set and Python set;
* the plain C host (fltrack/toolchains/c/fmi2_host.c), its own stepping clock and its whole
  process, both sets (the Python set with LD_PRELOAD of libpython);
* the native loop (fltrack/toolchains/c/fmi2_batch.c: the C host as a library, no rows, the
  sweep's figures computed while it steps; instantiation to freeing);
* libcosim and ecos (libcosimpy, ecospy) on the same FMUs packed as an .ssp (``fltrack
  pack``), their own timers of the run (each records every step: 4001 samples);
* a sweep's runs per CPU second of one worker, native and through the master
  (engine.run_one: wall time is not the figure on a shared machine);
* the seven-quadrotor formation (formation_late_nominal_compiled: 21 FMUs, 40 s at 10 ms),
  through fltrack's master and in the C host: its real-time factor (40 s / wall time);
* whole processes a user waits for: ``fltrack --help`` and ``fltrack run case_iii_compiled
  --no-plots --quiet`` (interpreter start, imports, checks, the run, the summary).

Below the table: the master's ratio to the C host's stepping (both write the same 801
rows: the target of a lean master step is <= 2x) and the formation's real-time factors.

Repetitions are interleaved (one of each per round), medians; the ratio is the row's time
over the native loop's (for the sweep rates, the native rate over the row's).  The machine
and its load average are printed: on a loaded machine read the ratios.

Usage: python benchmarks/bench_table.py [--repeat N] [--sweep-runs N] [--no-python]
"""
import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))


def load():
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def master_time(scenario, tmp):
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario(scenario)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record, **sc.master_options())
    res = sim.run(sc.experiment, Path(tmp) / f"{scenario}.csv")
    assert res.completed, res.error
    return res.wall_time


def c_host(scenario, tmp):
    """A callable: (stepping s by the host's clock, whole process s) of one run."""
    from fltrack.toolchains.c_host import auto_setup, compile_host, run_host, write_plan
    folder = Path(tmp) / f"host_{scenario}"
    host = compile_host(folder)
    plan, _ = write_plan(scenario, folder / "plan.txt")
    setup = auto_setup(plan)    # once (nm of the binaries): "none", or LD_PRELOAD of libpython

    def once():
        t0 = time.perf_counter()
        run = run_host(host, plan, folder / "c.csv", setup=setup)
        whole = time.perf_counter() - t0
        assert run.returncode == 0, run.stderr
        return float(run.stderr.split(" rows, ")[1].split(" s stepping")[0]), whole
    return once


def native_loop(tmp):
    """A callable: seconds of one native run of case (iii) compiled (Batch.run)."""
    from fltrack.studies.scenario import load_scenario
    from fltrack.toolchains.sweep_native import NativeSystem

    class Run:   # the base scenario's run: no swept parameter
        params, values, experiment = {}, {}, {}
    sc = load_scenario("case_iii_compiled")
    system = NativeSystem(sc)

    def once():
        t0 = time.perf_counter()
        error, figures, _ = system.run(sc, Run, 10.0)
        assert error is None and figures
        return time.perf_counter() - t0
    return once


def other_tool(tool, tmp):
    """A callable: the tool's own run time of the packed case_iii_compiled (or None with the
    reason it cannot run here)."""
    from fltrack.cli import main
    from fltrack.studies.scenario import load_scenario
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_libcosim
    ssp = Path(tmp) / "case_iii_compiled.ssp"
    if not ssp.is_file():
        assert main(["pack", "case_iii_compiled", "--out", str(ssp), "--force"]) == 0
    sc = load_scenario("case_iii_compiled")
    variables = [v for v in sc.record] or ["controller.thrust"]
    fn = run_libcosim if tool == "libcosim" else run_ecos

    def once():
        info = fn(ssp, 0.01, 40.0, variables, Path(tmp) / f"{tool}.csv")
        return info["run_time"]
    try:
        once()
    except RuntimeError as exc:
        return None, str(exc).splitlines()[0]
    return once, None


def process(argv, tmp):
    """A callable: seconds of one whole fltrack process (argv after 'fltrack')."""
    import subprocess
    exe = Path(sys.executable).with_name("fltrack")

    # as on a user's machine: Python caches the compiled bytecode (a sandbox's
    # PYTHONDONTWRITEBYTECODE would make every start compile fltrack's modules again), warm
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def once():
        out = Path(tmp) / "proc"
        t0 = time.perf_counter()
        subprocess.run([str(exe), *[a.replace("{out}", str(out)) for a in argv]], check=True,
                       capture_output=True, env=env)
        return time.perf_counter() - t0
    once()
    return once


def sweep_rates(n, tmp):
    from bench_sweep_native import one_worker
    return one_worker(n, tmp)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sweep-runs", type=int, default=20)
    ap.add_argument("--no-python", action="store_true", help="skip the Python set's rows")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="fltrack-bench-table-")
    from bench_compiled_loop import lscpu
    print(lscpu())
    print(f"load average before: {load()}")
    timers = {"fltrack master, compiled": lambda: master_time("case_iii_compiled", tmp)}
    host_c = c_host("case_iii_compiled", tmp)
    timers["C host stepping (801 rows), compiled"] = lambda: host_c()[0]
    timers["C host whole process, compiled"] = lambda: host_c()[1]
    timers["native loop (no rows, figures in C), compiled"] = native_loop(tmp)
    skipped = {}
    for tool in ("libcosim", "ecos"):
        once, why = other_tool(tool, tmp)
        if once is None:
            skipped[f"{tool}, compiled"] = why
        else:
            timers[f"{tool} (own run timer, every step recorded), compiled"] = once
    formation = "formation_late_nominal_compiled"
    timers["formation of 7 (21 FMUs), fltrack master, compiled"] = (
        lambda: master_time(formation, tmp))
    host_f = c_host(formation, tmp)
    timers["formation of 7 (21 FMUs), C host stepping, compiled"] = lambda: host_f()[0]
    timers["process: fltrack --help"] = process(["--help"], tmp)
    timers["process: fltrack run case_iii_compiled --no-plots"] = process(
        ["run", "case_iii_compiled", "--no-plots", "--quiet", "--force", "--out", "{out}"], tmp)
    if not a.no_python:
        timers["fltrack master, Python set"] = lambda: master_time("case_iii", tmp)
        host_p = c_host("case_iii", tmp)
        timers["C host stepping (801 rows), Python set"] = lambda: host_p()[0]
    times = {k: [] for k in timers}
    for _ in range(a.repeat):
        for k, fn in timers.items():
            times[k].append(fn())
    rates = sweep_rates(a.sweep_runs, tmp)
    print(f"load average after: {load()}")
    native = statistics.median(times["native loop (no rows, figures in C), compiled"])
    print(f"\ncase (iii), 40 s, h = 10 ms, 4000 steps; medians of {a.repeat} interleaved "
          "rounds; ratio = time / the native loop's\n")
    print(f"| {'what':58s} | {'median':>10s} | {'per step':>9s} | {'x native':>8s} |")
    print(f"|{'-' * 60}|{'-' * 12}|{'-' * 11}|{'-' * 10}|")
    for k, v in times.items():
        m = statistics.median(v)
        step = "" if k.startswith("process") else f"{m / 4000 * 1e6:6.2f} us"
        print(f"| {k:58s} | {m * 1e3:7.1f} ms | {step:>9s} | {m / native:7.2f}x |")
    for k, why in skipped.items():
        print(f"| {k:58s} | not run: {why[:60]}")
    med = {k: statistics.median(v) for k, v in times.items()}
    n_cpu, m_cpu = rates["native"][1], rates["master"][1]
    print(f"| {'sweep, one worker, native: runs per CPU second':58s} | {n_cpu:10.1f} |"
          f" {'':9s} | {1.0:7.2f}x |")
    print(f"| {'sweep, one worker, master: runs per CPU second':58s} | {m_cpu:10.1f} |"
          f" {'':9s} | {n_cpu / m_cpu:7.2f}x |")
    ratio = med["fltrack master, compiled"] / med["C host stepping (801 rows), compiled"]
    print(f"\nfltrack master / C host stepping, compiled set, same 801 rows: {ratio:.2f}x "
          f"(target <= 2x: {'met' if ratio <= 2 else 'NOT met'})")
    for what in ("fltrack master", "C host stepping"):
        wall = med[f"formation of 7 (21 FMUs), {what}, compiled"]
        print(f"formation of 7 (21 FMUs), 40 s, {what}: real-time factor {40.0 / wall:.0f}")
    for what, target in (("fltrack --help", 0.15), ("fltrack run case_iii_compiled --no-plots",
                                                      0.35)):
        m = med[f"process: {what}"]
        print(f"{what}: {m:.3f} s whole process (target <= {target} s: "
              f"{'met' if m <= target else 'NOT met'})")


if __name__ == "__main__":
    main()
