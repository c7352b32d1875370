"""Benchmark (issue 11): the compiled FMU set (fmus/compiled/, generated from the cores by
fltrack/build/compiled.py) in closed loop, against the Python FMUs.

Every block that has a compiled build (fltrack.build.compiled.COMPILED_BLOCKS) is taken from
fmus/compiled/, the others stay the Python FMUs; the script says which.  In one process,
interleaved repetitions, medians:

(a) case (iii), 40 s, h = 10 ms, the scenario's output interval (50 ms), Gauss-Seidel,
    through fltrack's master: the Python-FMU loop against the compiled loop, microseconds
    per communication step of CoSimulation.run (instantiation, initialization, stepping,
    recording and freeing: Result.wall_time), and the ratio (target <= 0.25).  The largest
    difference of the recorded signals (0 expected: tests/test_compiled_loop.py).  Then
    where the compiled loop's time goes: the FMI calls of each component through the
    master's own instances (set inputs, step, get outputs, timed alone), the CSV rows
    (csv.writer, the same rows), and the rest (the master's bookkeeping), and the floor of
    one FMI call from Python: fmi2GetReal of no variable (the C function does nothing)
    through fmpy's prototype and through the master's prebuilt call, and fmpy's
    FMU2Slave.doStep of the compiled controller.
(b) the same loop in the plain C host (fltrack/toolchains/c/fmi2_host.c): microseconds per step from the
    host's own stepping clock (stepping + recording), with the scenario's output interval
    and with one row every 4 s (the loop alone); target <= 10 us.  If every block is
    compiled, the host runs without libpython (no LD_PRELOAD, no -p): a pythonfmu FMU
    could not even load.
(c) the formation of 7 (scenario formation_nominal, 21 FMUs), 40 s at 10 ms: real-time
    factor of CoSimulation.run with the compiled set (target >= 50x) and with the Python
    FMUs.

The FMUs are those of fmus/ and fmus/compiled/ (`make bench` runs `fltrack build` first; a
missing compiled FMU is built).

Usage: python benchmarks/bench_compiled_loop.py [--repeat N] [--skip-formation]
"""
import argparse
import ctypes
import csv
import io
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STOP, H = 40.0, 0.01
STEPS = round(STOP / H)


def lscpu():
    """The lscpu lines that say what the machine is."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    except OSError:
        from bench_paper_run import machine
        return machine()
    keep = ("Model name", "CPU(s)", "Thread(s) per core", "CPU max MHz", "L2 cache",
            "L3 cache", "Hypervisor vendor")
    lines = [" ".join(l.split()) for l in out.splitlines() if l.split(":")[0] in keep]
    return "; ".join(lines) + f"; Python {sys.version.split()[0]}"


def compiled_scenario(name, folder, blocks):
    """A copy of scenarios/<name>.toml in folder whose system file takes each block in
    blocks from fmus/compiled/ (only those components' sources change).  Returns the
    TOML's path."""
    from fltrack.blocks import FMU_DIR, SCENARIO_DIR
    from fltrack.studies.scenario import load_scenario
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sc_toml = SCENARIO_DIR / f"{name}.toml"
    text = sc_toml.read_text()
    system = re.search(r'^system\s*=\s*"([^"]+)"', text, re.M).group(1)
    ssd_path = SCENARIO_DIR / system
    ssd = ssd_path.read_text()
    for b in blocks:
        old = f'source="../../fmus/{b}.fmu"'
        assert old in ssd, (name, old)
        ssd = ssd.replace(old, f'source="{FMU_DIR}/compiled/{b}.fmu"')
    ssd = ssd.replace('source="../../fmus/', f'source="{FMU_DIR}/')
    (folder / "SystemStructure.ssd").write_text(ssd)
    sub = ssd_path.parent.relative_to(SCENARIO_DIR).as_posix()
    text = text.replace(f'"{system}"', f'"{folder / "SystemStructure.ssd"}"')
    text = text.replace(f'"{sub}/', f'"{SCENARIO_DIR / sub}/')
    toml = folder / f"{name}_compiled.toml"
    toml.write_text(text)
    load_scenario(toml)  # it loads
    return toml


def master_run(scenario, csv_path, output_interval=None):
    """(Result.wall_time, CPU seconds of run(), load seconds, the CoSimulation) of one run
    (the CPU time of this process: the machine is shared, waiting for a core is not in it)."""
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario, with_options
    sc = with_options(load_scenario(scenario), stop=STOP, output_interval=output_interval)
    t0 = time.perf_counter()
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    sim._load()
    load = time.perf_counter() - t0
    cpu = time.process_time()
    res = sim.run(sc.experiment, csv_path)
    cpu = time.process_time() - cpu
    assert res.completed, res.error
    return res.wall_time, cpu, load, sim


def instance_calls(fmu, ins, outs, steps=4000):
    """CPU us per (set_inputs, do_step, get_outputs) of one FMU through the master's
    FmuInstance, default inputs (the call path of the loop, not its numbers)."""
    from fmpy import extract

    from fltrack.master.fmi_log import FmiLogger
    from fltrack.master.instances import FmuInstance
    from fltrack.master.model_info import model_info_from_fmu
    info = model_info_from_fmu(fmu)
    inst = FmuInstance("bench", fmu, info, extract(str(fmu)), FmiLogger(False))
    inst.instantiate()
    inst.setup(0.0, STOP)
    inst.configure(ins, outs)
    inst.enter_init()
    inst.exit_init()
    u = [float(info.variables[n].start or 0.0) for n in ins]
    t = 0.0
    t0 = time.process_time()
    for k in range(1, steps + 1):
        inst.set_inputs(u, t)
        inst.do_step(t, H)
        t = k * H
        inst.get_outputs(t)
    us = (time.process_time() - t0) / steps * 1e6
    inst.close()
    return us


def call_floor(fmu, n=20000):
    """CPU us per call: fmi2GetReal of no variable through fmpy's prototype, through the
    master's prebuilt call; FMU2Slave.doStep (fmpy) of this FMU."""
    from functools import partial

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from fltrack.master.instances import _raw_call
    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="floor")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    get = s._functions["fmi2GetReal"]
    vr, val = (ctypes.c_uint * 1)(), (ctypes.c_double * 1)()
    c = s.component
    t0 = time.process_time()
    for _ in range(n):
        get(c, vr, 0, val)
    fmpy_get = (time.process_time() - t0) / n * 1e6
    raw = partial(_raw_call(get), ctypes.c_void_p(c), vr, ctypes.c_size_t(0), val)
    t0 = time.process_time()
    for _ in range(n):
        raw()
    raw_get = (time.process_time() - t0) / n * 1e6
    t = 0.0
    t0 = time.process_time()
    for k in range(1, n + 1):
        s.doStep(t, H)
        t = k * H
    do_step = (time.process_time() - t0) / n * 1e6
    s.terminate()
    s.freeInstance()
    return fmpy_get, raw_get, do_step


def csv_rows(n_cols, rows):
    """CPU us per csv.writer row of n_cols random floats (17 digits mostly: an upper bound
    of a row of the run, whose values are often shorter)."""
    import random
    rng = random.Random(1)
    data = [[rng.uniform(-10, 10) for _ in range(n_cols)] for _ in range(64)]
    buf = io.StringIO()
    w = csv.writer(buf)
    t0 = time.process_time()
    for k in range(rows):
        w.writerow(data[k % 64])
    return (time.process_time() - t0) / rows * 1e6


def c_host_steps(host, scenario, tmp, output_interval, python_free, stop=STOP):
    """(us per step of the C host's stepping by its own wall clock, rows, CPU seconds of the
    whole host process: start-up, loading, stepping, rows)."""
    import resource

    from fltrack.studies.scenario import load_scenario, with_options
    from fltrack.toolchains import c_host
    sc = with_options(load_scenario(scenario), stop=stop, output_interval=output_interval)
    plan, _ = c_host.write_plan(sc, tmp / "plan.txt", tmp / "unzipped")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = c_host.run_host(host, plan, tmp / "c_host.csv",
                          setup="none" if python_free else "ld_preload")
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    m = re.search(r"(\d+) steps of \S+ s, (\d+) rows, ([\d.]+) s stepping", run.stderr)
    if run.returncode != 0 or m is None:
        raise RuntimeError(f"C host failed ({run.returncode}):\n{run.stderr[-2000:]}")
    return float(m.group(3)) / int(m.group(1)) * 1e6, int(m.group(2)), cpu


def med(v):
    return statistics.median(v)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-formation", action="store_true")
    args = ap.parse_args()
    import numpy as np

    from fltrack.build.compiled import COMPILED_BLOCKS, build_compiled
    from fltrack.build.fmi2 import build_all
    from fltrack.studies.results import Results
    from fltrack.toolchains import c_host
    build_all()
    blocks = [b for b in ("plant", "exosystem", "controller") if b in COMPILED_BLOCKS]
    # `make bench` builds first (fltrack build); the exosystem's gcc -O2 alone takes minutes
    fmus = {b: (ROOT / "fmus" / "compiled" / f"{b}.fmu") for b in blocks}
    fmus = {b: f if f.is_file() else build_compiled(b) for b, f in fmus.items()}
    all_compiled = len(blocks) == 3
    print(f"machine: {lscpu()}")
    print("load average (1, 5, 15 min) at the start: %.1f %.1f %.1f" % os.getloadavg())
    print(f"compiled blocks: {', '.join(blocks)}"
          + ("" if all_compiled else f"; Python FMU: "
             f"{', '.join(b for b in ('plant', 'exosystem', 'controller') if b not in blocks)}"))
    with tempfile.TemporaryDirectory(prefix="bench_compiled_loop_") as tmp:
        tmp = Path(tmp)
        toml = compiled_scenario("case_iii", tmp / "case_iii", blocks)
        # (a) the master
        walls = {"python": [], "compiled": []}
        cpus = {"python": [], "compiled": []}
        loads = {"python": [], "compiled": []}
        for rep in range(args.repeat):
            for kind, sc in (("python", "case_iii"), ("compiled", toml)):
                wall, cpu, load, sim = master_run(sc, tmp / f"{kind}.csv")
                walls[kind].append(wall / STEPS * 1e6)
                cpus[kind].append(cpu / STEPS * 1e6)
                loads[kind].append(load)
                if kind == "compiled":
                    coupling = sim.coupling
        py, cc = Results(tmp / "python.csv"), Results(tmp / "compiled.csv")
        diff = max(float(np.max(np.abs(py[n] - cc[n]))) for n in py.columns)
        p, c = med(walls["python"]), med(walls["compiled"])
        print(f"\n(a) case (iii), {STOP:g} s at h = {H * 1e3:g} ms, output every 50 ms, "
              f"Gauss-Seidel, fltrack's master; {args.repeat} interleaved repetitions, median "
              "us per step of CoSimulation.run (min):")
        print(f"  Python FMUs      {p:8.1f}  ({min(walls['python']):.1f})   load "
              f"{med(loads['python']) * 1e3:.0f} ms")
        print(f"  compiled set     {c:8.1f}  ({min(walls['compiled']):.1f})   load "
              f"{med(loads['compiled']) * 1e3:.0f} ms")
        pc, ccpu = med(cpus["python"]), med(cpus["compiled"])
        print(f"  compiled / Python: {c / p:.3f} (target <= 0.25); max |difference| of the "
              f"{len(py.columns)} recorded signals: {diff!r}")
        print(f"  CPU time of run() per step: Python FMUs {pc:.1f}, compiled set {ccpu:.1f}, "
              f"ratio {ccpu / pc:.3f}")
        # where the compiled loop's time goes
        calls = {}
        for name in coupling.order:
            if name not in blocks:   # the component names of case (iii) are the blocks'
                continue
            ins = [l.dst_var for l in coupling.links[name]]
            calls[name] = med([instance_calls(fmus[name], ins, coupling.fetch[name])
                               for _ in range(3)])
        rows_per_step = 1 / 5
        row = med([csv_rows(len(py.columns), 4000) for _ in range(3)])
        fmpy_get, raw_get, do_step = call_floor(fmus[blocks[-1]])
        print(f"  where the compiled loop's {ccpu:.1f} us of CPU per step go (each part timed "
              "alone on CPU time, median of 3):")
        for name, us in calls.items():
            print(f"    {name:11s} set inputs + step + get outputs (master's instance) "
                  f"{us:6.2f}")
        rest = ccpu - sum(calls.values()) - row * rows_per_step
        print(f"    CSV row of {len(py.columns)} random floats, {row:.2f} us, every 5th step "
              f"{row * rows_per_step:6.2f}")
        print(f"    the rest (master bookkeeping, set-up, Python FMUs if any)    {rest:6.2f}")
        print(f"  floor of one FMI call from Python: fmi2GetReal of 0 variables "
              f"{fmpy_get:.2f} us (fmpy's prototype), {raw_get:.2f} us (master's prebuilt "
              f"call); FMU2Slave.doStep of compiled {blocks[-1]} {do_step:.2f} us")
        # (b) the C host
        host = c_host.compile_host(tmp / "host")
        per, per_loop, cpu_rows, cpu_loop = [], [], [], []
        short = 4.0     # CPU per step = (CPU of 40 s - CPU of 4 s) / 3600 steps: no start-up
        n_diff = STEPS - round(short / H)
        for rep in range(args.repeat):
            us, rows, cpu = c_host_steps(host, toml, tmp / "ch", 0.05, all_compiled)
            cpu_s = c_host_steps(host, toml, tmp / "ch", 0.05, all_compiled, short)[2]
            per.append(us)
            cpu_rows.append((cpu - cpu_s) / n_diff * 1e6)
            us2, rows2, cpu = c_host_steps(host, toml, tmp / "ch2", 4.0, all_compiled)
            cpu_s = c_host_steps(host, toml, tmp / "ch2", 4.0, all_compiled, short)[2]
            per_loop.append(us2)
            cpu_loop.append((cpu - cpu_s) / n_diff * 1e6)
        print(f"\n(b) the same loop in the plain C host (fltrack/toolchains/c/fmi2_host.c), "
              f"{'no libpython in the process' if all_compiled else 'LD_PRELOAD=libpython (a Python FMU is left)'}; "
              f"us per step, median of {args.repeat} (min): the host's wall clock of its "
              "stepping; the host's CPU time (40 s run minus 4 s run, / 3600 steps)")
        print(f"  rows every 50 ms ({rows} rows)   wall {med(per):7.2f} ({min(per):.2f})   "
              f"CPU {med(cpu_rows):7.2f} ({min(cpu_rows):.2f})   (target <= 10)")
        print(f"  rows every 4 s ({rows2} rows)      wall {med(per_loop):7.2f} "
              f"({min(per_loop):.2f})   CPU {med(cpu_loop):7.2f} ({min(cpu_loop):.2f})   "
              "(the loop alone)")
        print(f"  so one CSV row of {len(py.columns)} floats costs ~"
              f"{(med(cpu_rows) - med(cpu_loop)) * 5:.1f} us of CPU in the host")
        # (c) the formation
        if args.skip_formation:
            print("load average (1, 5, 15 min) at the end: %.1f %.1f %.1f" % os.getloadavg())
            return
        ftoml = compiled_scenario("formation_nominal", tmp / "formation", blocks)
        fw = {"python": [], "compiled": [], "compiled, rows at 0 and 40 s only": []}
        fcpu = {k: [] for k in fw}
        for rep in range(max(1, args.repeat // 2)):
            for kind, sc, oi in (("python", "formation_nominal", None), ("compiled", ftoml, None),
                                 ("compiled, rows at 0 and 40 s only", ftoml, STOP)):
                wall, cpu, _, _ = master_run(sc, tmp / f"f_{kind[:8]}{oi}.csv", oi)
                fw[kind].append(wall)
                fcpu[kind].append(cpu)
        fpy, fcc = Results(tmp / "f_pythonNone.csv"), Results(tmp / "f_compiledNone.csv")
        fdiff = max(float(np.max(np.abs(fpy[n] - fcc[n]))) for n in fpy.columns)
        print(f"\n(c) formation of 7 (21 FMUs), {STOP:g} s at h = {H * 1e3:g} ms, output every "
              f"50 ms ({len(fpy.columns)} columns), CoSimulation.run, median of "
              f"{len(fw['python'])}:")
        for kind, v in fw.items():
            m, mc = med(v), med(fcpu[kind])
            print(f"  {kind:34s} wall {m:6.2f} s  real-time factor {STOP / m:6.1f}x  "
                  f"{m / STEPS * 1e6:7.1f} us/step;  CPU {mc:6.2f} s  {STOP / mc:6.1f}x"
                  + ("   (target >= 50x)" if kind == "compiled" else ""))
        rows_cpu = med(fcpu["compiled"]) - med(fcpu["compiled, rows at 0 and 40 s only"])
        print(f"  the 801 rows of {len(fpy.columns)} floats: {rows_cpu:.2f} s of CPU "
              f"({rows_cpu / STEPS * 1e6:.1f} us per step)")
        print(f"  max |difference| of the {len(fpy.columns)} recorded signals: {fdiff!r}")
    print("load average (1, 5, 15 min) at the end: %.1f %.1f %.1f" % os.getloadavg())


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "benchmarks"))
    main()
