"""Benchmark: the paper's run, case (iii), 40 s at h = 10 ms (4000 communication steps).

Prints, from one process and interleaved repetitions (the machine is shared and noisy, so
ratios come from the same run):

* FMU load time: model descriptions, unpacking, dlopen, fmi2Instantiate of the three FMUs
  (fmpy itself imported before timing; its import is reported separately),
* the co-simulation through the three FMUs (fmpy FMU2Slave, pythonfmu's binary),
* the same master looping the same model cores in-process (no FMI),
* a minimal hand-written Gauss-Seidel loop of the same cores (no master, no recording),
* the ratios, microseconds per step, and the cost of one FMI call of each kind,
* the whole command `fltrack run case_iii --no-plots --quiet` as a fresh process.

Usage: python benchmarks/bench_paper_run.py [--repeat N]
"""
import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STEPS = 4000


def machine():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def scenario():
    from fltrack.studies.scenario import load_scenario
    return load_scenario("case_iii")


def run_master(kind, out):
    from fltrack.master import CoSimulation
    sc = scenario()
    t0 = time.perf_counter()
    sim = CoSimulation(sc.system, sc.parameter_sets(), [], instances=kind)
    sim._load()
    load = time.perf_counter() - t0
    res = sim.run(sc.experiment, out)
    assert res.completed, res.error
    return load, res.wall_time, load + res.wall_time


def direct_loop():
    """The cores wired by hand, Gauss-Seidel exactly as the master does it."""
    from fltrack.master.instances import core_for
    from fltrack.ssp import component_parameters, read_system
    sc = scenario()
    system = read_system(sc.system)
    params = component_parameters(system, sc.parameter_sets())
    cores, states, inputs = {}, {}, {}
    for name in ("plant", "exosystem", "controller"):
        cls = core_for(name)
        iface = cls.interface
        p = {n: iface.var(n).start for n in iface.parameters}
        u = [iface.var(n).start for n in iface.inputs]
        for var, par in params[name].items():
            if var in p:
                p[var] = par.value
            else:
                u[iface.inputs.index(var)] = float(par.value)
        cores[name] = cls(p)
        states[name] = cores[name].initial_state()
        inputs[name] = u
    P, E, C = cores["plant"], cores["exosystem"], cores["controller"]
    xp, xe, xc = states["plant"], states["exosystem"], states["controller"]
    up, ue, uc = inputs["plant"], inputs["exosystem"], inputs["controller"]
    t0 = time.perf_counter()
    h, t = 0.01, 0.0
    yp = P.outputs(t, xp, up)
    ye = E.outputs(t, xe, ue)
    uc[0:15], uc[15:18] = yp[0:15], yp[18:21]   # o, R, v_world | Omega_body
    uc[18:33] = ye[0:15]
    yc = C.outputs(t, xc, uc)
    for k in range(STEPS):
        up[0:4] = yc[0:4]
        xp = P.step(t, h, xp, up)
        yp = P.outputs(t + h, xp, up)
        xe = E.step(t, h, xe, ue)
        ye = E.outputs(t + h, xe, ue)
        uc[0:15], uc[15:18] = yp[0:15], yp[18:21]
        uc[18:33] = ye[0:15]
        xc = C.step(t, h, xc, uc)
        yc = C.outputs(t + h, xc, uc)
        t = (k + 1) * h
    return time.perf_counter() - t0, yp[0:3]



def fmi_call_costs(n=20000):
    """Microseconds per fmi2GetReal / fmi2SetReal / fmi2DoStep on the controller FMU."""
    from fltrack.testing import FmuRunner
    r = FmuRunner(ROOT / "fmus" / "controller.fmu", "bench")
    r.init()
    ins = [v for v in r.md.modelVariables if v.causality == "input"]
    outs = [v for v in r.md.modelVariables if v.causality == "output"]
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference
    ivr = (fmi2ValueReference * len(ins))(*[v.valueReference for v in ins])
    ival = (fmi2Real * len(ins))(*[float(v.start) for v in ins])
    ovr = (fmi2ValueReference * len(outs))(*[v.valueReference for v in outs])
    oval = (fmi2Real * len(outs))()
    f = r.f
    out = {}
    t0 = time.perf_counter()
    for _ in range(n):
        f["fmi2SetReal"](r.c, ivr, 0, ival)
    out["fmi2SetReal, 0 values"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        f["fmi2SetReal"](r.c, ivr, len(ins), ival)
    out[f"fmi2SetReal, {len(ins)} values"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        f["fmi2GetReal"](r.c, ovr, len(outs), oval)
    out[f"fmi2GetReal, {len(outs)} values"] = (time.perf_counter() - t0) / n * 1e6
    core = r.fmu  # noqa: F841  (keep the library loaded)
    r.free()
    return out


def cli_run():
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "fltrack.cli", "run", "case_iii", "--no-plots",
                        "--quiet", "--out", d], check=True, stdout=subprocess.DEVNULL, env=env)
        return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    from fltrack.build.fmi2 import build_all
    build_all()
    t0 = time.perf_counter()
    import fmpy  # noqa: F401
    import fmpy.fmi2  # noqa: F401
    fmpy_import = time.perf_counter() - t0
    print(f"machine: {machine()}")
    print(f"case (iii), 40 s, h = 10 ms, {STEPS} steps, Gauss-Seidel; {args.repeat} interleaved repetitions")
    rows = {"fmu": [], "core": [], "direct": []}
    loads = []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.repeat):
            load, wall, total = run_master("fmu", Path(d) / "fmu.csv")
            rows["fmu"].append(wall)
            loads.append(load)
            rows["core"].append(run_master("core", Path(d) / "core.csv")[1])
            rows["direct"].append(direct_loop()[0])
    med = {k: statistics.median(v) for k, v in rows.items()}
    mn = {k: min(v) for k, v in rows.items()}
    print(f"fmpy import (once per process): {fmpy_import * 1e3:.0f} ms")
    print(f"FMU load (3 FMUs: read, unpack, dlopen, instantiate): median {statistics.median(loads) * 1e3:.0f} ms, "
          f"min {min(loads) * 1e3:.0f} ms")
    for k, label in (("fmu", "through the FMUs (master)"), ("core", "cores in-process (same master)"),
                     ("direct", "cores, minimal direct loop")):
        print(f"{label:34s} median {med[k]:.3f} s  min {mn[k]:.3f} s  "
              f"= {med[k] / STEPS * 1e6:.0f} us/step")
    print(f"ratio FMU / same master on cores: median {med['fmu'] / med['core']:.2f} "
          f"(per-repetition: {', '.join(f'{a / b:.2f}' for a, b in zip(rows['fmu'], rows['core']))})")
    print(f"ratio FMU / minimal direct loop:  median {med['fmu'] / med['direct']:.2f}")
    print(f"FMU run incl. load, in-process: median {statistics.median(loads) + med['fmu']:.3f} s "
          f"(+ {fmpy_import:.2f} s fmpy import in a fresh process)")
    for name, us in fmi_call_costs().items():
        print(f"one {name:26s}: {us:.1f} us")
    cli = [cli_run() for _ in range(3)]
    print(f"whole command 'fltrack run case_iii --no-plots' (fresh process): "
          f"median {statistics.median(cli):.2f} s, min {min(cli):.2f} s")


if __name__ == "__main__":
    main()
