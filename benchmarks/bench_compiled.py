"""Benchmark: one co-simulation step of the plant, compiled (fmus/compiled/plant.fmu,
generated from PlantCore; docs/compiled.md) against the Python FMU (fmus/plant.fmu) and the
core in-process.

Per configuration (h = 10 ms, max_substep = 10 ms: one RKMK4 substep; and h = 50 ms: five),
interleaved repetitions, the median of the repetitions' microseconds per step:

* fmi2DoStep of each FMU through fmpy's FMU2Slave (ctypes call included),
* fmi2SetReal (10 inputs) + fmi2DoStep + fmi2GetReal (22 outputs), what a master does,
* PlantCore.step in-process (no FMI),
* the generated substep function alone, called from a small C loop (no FMI, no ctypes;
  needs gcc),

and the agreement of the two FMUs' outputs after all the steps (bit-identical expected).

Then the exosystem's fmi2DoStep, compiled and Python FMU (the leader's exact step, a
follower's RKMK4 substep with its observer), and the closed loop of case (iii) through
fltrack's master (Gauss-Seidel, h = 10 ms): the Python-FMU loop against the loop with the
compiled plant and the compiled controller swapped in (the exosystem the Python FMU) and
against the loop of all three compiled (fmus/compiled/exosystem.fmu too), wall time
of CoSimulation.run per communication step (instantiation, initialization and the CSV
recording included, the same in both), interleaved repetitions, median; and the largest
difference of the recorded signals (0 expected).  The same loop in FMI 3.0 throughout: the
Python FMI 3 FMUs (fmus/fmi3/) against the compiled FMI 3 plant and controller
(fmus/compiled/fmi3/).

Usage: python benchmarks/bench_compiled.py [--repeat N] [--steps N] [--loop-stop SECONDS]
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_paper_run import machine  # noqa: E402


def slave(path, name):
    return slave_with(path, name, None, {})


C_TIMER = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "blk_names.h"  /* blk_substep: the plant's prefixed fltrack_plant_blk_substep */
#include "blk_gen.h"
int main(void) {
    double p[27] = {1, 1, 1, 2, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0.1, -0.2, 0.3, 0.01};
    double x[18] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0.1, -0.2, 0.3}, x1[18];
    double u[10] = {12.0, 0.1, -0.2, 0.05, 0.3, -0.1, 0.2, 0.01, -0.02, 0.03}, t = 0, h = 0.01;
    const double *arg[6] = {p, x, u, &t, &h, &t};  /* t0: the step's start */
    double *res[2] = {x1, 0};  /* (x1, the guards' values: not asked for) */
    double w[blk_substep_SZ_W + 1];
    struct timespec a, b;
    long n = 2000000, k;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; k++) { blk_substep(arg, res, 0, w, 0); x[9] = x1[9] * 1e-300; }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.4f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n / 1e3);
    return 0;
}
"""


def substep_in_c(fmu):
    """us per call of the generated blk_substep from a C loop (None without gcc)."""
    import shutil
    import subprocess
    import tempfile
    import zipfile
    if shutil.which("gcc") is None:
        return None
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(fmu) as zf:
        for n in ("blk_gen.c", "blk_gen.h", "blk_names.h"):
            (Path(tmp) / n).write_bytes(zf.read(f"sources/{n}"))
        (Path(tmp) / "main.c").write_text(C_TIMER)
        exe = Path(tmp) / "timer"
        subprocess.run(["gcc", "-std=c99", "-O2", f"-I{tmp}", str(Path(tmp) / "main.c"),
                        str(Path(tmp) / "blk_gen.c"), "-o", str(exe), "-lm"], check=True)
        return min(float(subprocess.run([str(exe)], capture_output=True, text=True,
                                        check=True).stdout) for _ in range(3))


def _time_loops(scenarios, stop, repeat, tmp):
    """({kind: median us per step}, {kind: largest |difference| of its recorded signals from
    the first kind's}) of case (iii) loops ({kind: scenario}) run interleaved through
    fltrack's master."""
    import numpy as np

    from fltrack.master import CoSimulation
    from fltrack.studies.results import Results
    from fltrack.studies.scenario import load_scenario, with_options
    h = 0.01
    times = {k: [] for k in scenarios}
    res = {}
    for rep in range(repeat):
        for kind, scenario in scenarios.items():
            sc = with_options(load_scenario(scenario), step=h, output_interval=h, stop=stop)
            csv = Path(tmp) / f"{kind}{rep}.csv"
            t0 = time.perf_counter()
            sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
            result = sim.run(sc.experiment, csv)
            times[kind].append((time.perf_counter() - t0) / round(stop / h) * 1e6)
            assert result.completed, result.error
            res[kind] = Results(csv)
    first, *others = list(res)
    diff = {k: max(float(np.max(np.abs(res[first][n] - res[k][n]))) for n in res[first].columns)
            for k in others}
    return {k: statistics.median(v) for k, v in times.items()}, diff
def exosystem_steps(steps, repeat):
    """{configuration: {fmu kind: median us per fmi2DoStep}} of the exosystem at h = 10 ms:
    the leader of case (iii) (the exact step) and a follower (one RKMK4 substep with its
    observer, 4 neighbours), compiled and Python FMU through fmpy."""
    from fltrack.build.compiled import build_compiled
    from fltrack.build.fmi2 import build_fmu
    from fltrack.exosystem.interface import INTERFACE
    fmus = {"compiled": build_compiled("exosystem", ROOT / "fmus" / "compiled"),
            "python": build_fmu("exosystem", ROOT / "fmus", reference=False)}
    configs = {"leader, exact step": {},
               "follower, RKMK4": {"leader": False, "kappa": 0.7, "nbr1_weight": 1.0,
                                   "nbr3_weight": 0.5, "nbr4_weight": 2.0, "nbr6_weight": 0.25}}
    out = {}
    for what, extra in configs.items():
        times = {k: [] for k in fmus}
        for rep in range(repeat):
            for kind, path in fmus.items():
                s = slave_with(path, f"exo_{kind}{rep}", INTERFACE, extra)
                t, h = 0.0, 0.01
                t0 = time.perf_counter()
                for _ in range(steps):
                    s.doStep(t, h)
                    t += h
                times[kind].append((time.perf_counter() - t0) / steps * 1e6)
                s.terminate()
                s.freeInstance()
        out[what] = {k: statistics.median(v) for k, v in times.items()}
    return out


def slave_with(path, name, iface, params):
    """An initialized FMU2Slave with the given Real and Boolean parameters."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for n, v in params.items():
        if iface.var(n).type == "Boolean":
            s.setBoolean([iface.index[n]], [bool(v)])
        else:
            s.setReal([iface.index[n]], [v])
    s.exitInitializationMode()
    return s


def loop_benchmark(stop, repeat):
    """({kind: median us per step}, {kind: max |difference| of the recorded signals from the
    Python-FMU loop}) for case (iii) over stop seconds: the Python FMUs, the compiled plant +
    controller, all three compiled."""
    import tempfile

    from fltrack.build.compiled import build_compiled
    from fltrack.testing import swap_second, swapped_scenario
    plant = build_compiled("plant", ROOT / "fmus" / "compiled")
    ctrl = build_compiled("controller", ROOT / "fmus" / "compiled")
    exo = build_compiled("exosystem", ROOT / "fmus" / "compiled")
    with tempfile.TemporaryDirectory(prefix="bench_loop_") as tmp:
        tmp = Path(tmp)
        toml = swap_second(swapped_scenario(tmp / "swap", "plant", plant), "controller", ctrl)
        toml3 = swap_second(swap_second(swapped_scenario(tmp / "swap3", "plant", plant),
                                        "controller", ctrl), "exosystem", exo)
        med, diff = _time_loops({"python": "case_iii", "compiled": toml, "compiled3": toml3},
                                stop, repeat, tmp)
    return med, diff


def loop_benchmark3(stop, repeat):
    """The same in FMI 3.0 throughout: the Python FMI 3 FMUs (fmus/fmi3/) against the loop
    with the compiled FMI 3 FMUs (fmus/compiled/fmi3/)."""
    import tempfile

    from fltrack.build.compiled import build_compiled3
    from fltrack.build.fmi3 import build_fmu3
    from fltrack.testing import scenario_with_fmus
    py3 = {b: build_fmu3(b, ROOT / "fmus" / "fmi3") for b in ("plant", "exosystem", "controller")}
    cc3 = dict(py3, **{b: build_compiled3(b, ROOT / "fmus" / "compiled" / "fmi3")
                       for b in ("plant", "exosystem", "controller")})
    with tempfile.TemporaryDirectory(prefix="bench_loop3_") as tmp:
        tmp = Path(tmp)
        med, diff = _time_loops({"python": scenario_with_fmus(tmp / "py3", py3),
                                 "compiled": scenario_with_fmus(tmp / "cc3", cc3)},
                                stop, repeat, tmp)
    return med["python"], med["compiled"], diff["compiled"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--loop-stop", type=float, default=10.0,
                    help="simulated seconds of the case (iii) loop benchmark (0: skip it)")
    args = ap.parse_args()
    from fltrack.build.compiled import build_compiled, instruction_counts
    from fltrack.build.fmi2 import build_fmu
    from fltrack.plant.core import PlantCore
    from fltrack.plant.interface import INTERFACE
    py_fmu = build_fmu("plant", ROOT / "fmus", reference=False)
    c_fmu = build_compiled("plant", ROOT / "fmus" / "compiled")
    ins, outs = list(INTERFACE.input_vrs), list(INTERFACE.output_vrs)
    u = [12.0, 0.1, -0.2, 0.05, 0.3, -0.1, 0.2, 0.01, -0.02, 0.03]
    print(f"machine: {machine()}")
    print(f"traced instructions, plant: {instruction_counts('plant')}")
    print(f"traced instructions, controller: {instruction_counts('controller')}")
    print(f"traced instructions, exosystem: {instruction_counts('exosystem')}")
    us = substep_in_c(c_fmu)
    print(f"generated blk_substep alone (C loop, best of 3): "
          f"{'n/a (no gcc)' if us is None else f'{us:.3f} us'}")
    for h in (0.01, 0.05):
        times = {k: [] for k in ("compiled doStep", "python doStep", "compiled set+step+get",
                                 "python set+step+get", "PlantCore.step")}
        finals = {}
        for rep in range(args.repeat):
            for kind in ("compiled", "python"):
                s = slave(c_fmu if kind == "compiled" else py_fmu, f"{kind}{rep}")
                s.setReal(ins, u)
                t = 0.0
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    s.doStep(t, h)
                    t += h
                times[f"{kind} doStep"].append((time.perf_counter() - t0) / args.steps * 1e6)
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    s.setReal(ins, u)
                    s.doStep(t, h)
                    y = s.getReal(outs)
                    t += h
                times[f"{kind} set+step+get"].append((time.perf_counter() - t0) / args.steps * 1e6)
                finals[kind] = y
                s.terminate()
                s.freeInstance()
            core = PlantCore(INTERFACE.start_values())
            x = core.initial_state()
            t = 0.0
            t0 = time.perf_counter()
            for _ in range(args.steps):
                x = core.step(t, h, x, u)
                t += h
            times["PlantCore.step"].append((time.perf_counter() - t0) / args.steps * 1e6)
        med = {k: statistics.median(v) for k, v in times.items()}
        diff = max(abs(a - b) for a, b in zip(finals["compiled"], finals["python"]))
        print(f"\nh = {h} s ({round(h / 0.01)} substep(s)), {args.steps} steps x {args.repeat} "
              "repetitions, median us/step:")
        for k, v in med.items():
            print(f"  {k:24s} {v:9.2f}")
        print(f"  python/compiled doStep: {med['python doStep'] / med['compiled doStep']:.1f}x; "
              f"set+step+get: {med['python set+step+get'] / med['compiled set+step+get']:.1f}x")
        print(f"  max |compiled - python| of the outputs after {2 * args.steps} steps: {diff!r}")
    print(f"\nexosystem, h = 10 ms, {args.steps} steps x {args.repeat} repetitions, median "
          "us per fmi2DoStep (fmpy):")
    for what, med in exosystem_steps(args.steps, args.repeat).items():
        print(f"  {what:20s} compiled {med['compiled']:8.2f}  python {med['python']:8.2f}  "
              f"({med['python'] / med['compiled']:.1f}x)")
    if args.loop_stop > 0:
        med, diff = loop_benchmark(args.loop_stop, min(args.repeat, 3))
        py, cc, c3 = med["python"], med["compiled"], med["compiled3"]
        print(f"\ncase (iii) loop through the master, h = 10 ms, {args.loop_stop:g} s "
              f"({round(args.loop_stop / 0.01)} steps) x {min(args.repeat, 3)} repetitions, "
              "median us/step (CoSimulation.run):")
        print(f"  Python FMUs                          {py:9.1f}")
        print(f"  compiled plant + compiled controller {cc:9.1f}")
        print(f"  all three compiled                   {c3:9.1f}")
        print(f"  python/compiled: {py / cc:.2f}x (plant + controller), {py / c3:.2f}x (all "
              f"three); max |compiled - python| of the recorded signals: {diff!r}")
        py, cc, diff = loop_benchmark3(args.loop_stop, min(args.repeat, 3))
        print("\nthe same in FMI 3.0 (fmus/fmi3/ vs fmus/compiled/fmi3/), median us/step:")
        print(f"  Python FMI 3 FMUs                   {py:9.1f}")
        print(f"  compiled FMI 3 FMUs                 {cc:9.1f}")
        print(f"  python/compiled: {py / cc:.2f}x; max |compiled - python| of the recorded "
              f"signals: {diff!r}")


if __name__ == "__main__":
    main()
