"""Benchmark: what other tools' block kinds cost in the co-simulation loop, case (iii), 10 s
at h = 10 ms (1000 steps), Gauss-Seidel.

Prints, with interleaved repetitions in one run (the machine is shared and noisy, so the
ratios come from the same run), the stepping wall time per communication step:

* the plant as FMI 2.0 Co-Simulation (fmus/plant.fmu: pythonfmu's binary, RKMK4 substeps);
* the same plant's FMI 3.0 FMU (fmus/fmi3/plant.fmu) stepped as Model Exchange by the
  master (its own DOP853 over each step, rtol = atol = 1e-8, inputs held), and as FMI 3.0
  Co-Simulation (fmi3DoStep);
* the CasADi FMI 3.0 ME plant of system_tests/foreign (compiled C), wrapped the same way;
* the algebraic-loop iteration: the pythonfmu plant without dependency information (a loop
  {plant, controller}, solved at every communication point) against the same FMU with the
  scenario declaring its outputs free of feedthrough (no loop) -- as `fltrack run` in a
  subprocess each (pythonfmu's stock binary is not loaded into this process), reading
  summary.json: wall time and loop counts.

Usage: python benchmarks/bench_swaps.py [--repeat N]
"""
import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_paper_run import machine

ROOT = Path(__file__).resolve().parent.parent
STOP = 10.0


def exporters():
    spec = importlib.util.spec_from_file_location("bench_exporters",
                                                  ROOT / "system_tests" / "foreign" / "exporters.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def cosim(system, options, out):
    """Stepping seconds per communication step of case (iii) with the given system."""
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario, with_options
    sc = with_options(load_scenario("case_iii"), stop=STOP)
    sim = CoSimulation(system, sc.parameter_sets(), sc.record, component_options=options)
    res = sim.run(sc.experiment, out)
    assert res.completed, res.error
    return res.wall_time / res.steps


def cli_run(toml, out, extra=()):
    subprocess.run([sys.executable, "-m", "fltrack.cli", "run", str(toml), "--stop-time",
                    str(STOP), "--quiet", "--no-plots", "--out", str(out), *extra],
                   check=True, capture_output=True, cwd=ROOT)
    s = json.loads((Path(out) / "summary.json").read_text())
    return s["wall_time_s"] / s["steps"], s.get("algebraic_loops")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from fltrack.ssp import read_system
    from fltrack.studies.scenario import load_scenario
    from fltrack.testing import swapped_scenario
    print(machine())
    ex = exporters()
    tmp = Path(tempfile.mkdtemp(prefix="fltrack-bench-swaps-"))
    base = read_system(load_scenario("case_iii").system)
    fmi3 = read_system(load_scenario("case_iii").system)
    fmi3.component("plant").path = ROOT / "fmus" / "fmi3" / "plant.fmu"
    casadi = swapped_scenario(tmp / "casadi", "plant", ex.build_casadi_plant_me(tmp / "c"))
    casadi_sys = read_system(load_scenario(casadi).system)
    pyfmu = swapped_scenario(tmp / "pyfmu", "plant", ex.build_pythonfmu_plant_cs(tmp / "p"))
    cases = {
        "plant FMI 2.0 CS (fmus/plant.fmu)": lambda o: cosim(base, None, o),
        "plant FMI 3.0 CS (fmus/fmi3/plant.fmu)": lambda o: cosim(fmi3, {"plant": {"interface": "cs"}}, o),
        "plant FMI 3.0 as ME, wrapped (DOP853 1e-8)": lambda o: cosim(fmi3, {"plant": {"interface": "me"}}, o),
        "CasADi ME plant, wrapped (DOP853 1e-8)": lambda o: cosim(casadi_sys, None, o),
    }
    times = {k: [] for k in cases}
    loops = {"pythonfmu plant, loop solved": [], "pythonfmu plant, --no-feedthrough 'plant.*'": []}
    stats = None
    for r in range(args.repeat):
        for k, f in cases.items():
            times[k].append(f(tmp / f"r{r}.csv"))
        t, stats = cli_run(pyfmu, tmp / f"loop{r}")
        loops["pythonfmu plant, loop solved"].append(t)
        t, _ = cli_run(pyfmu, tmp / f"noloop{r}", ["--no-feedthrough", "plant.*"])
        loops["pythonfmu plant, --no-feedthrough 'plant.*'"].append(t)
    ref = statistics.median(times["plant FMI 2.0 CS (fmus/plant.fmu)"])
    print(f"case (iii), {STOP:g} s at h = 10 ms, Gauss-Seidel; stepping wall time per "
          f"communication step, median of {args.repeat} interleaved runs")
    for k, v in {**times, **loops}.items():
        m = statistics.median(v)
        print(f"  {k:48s} {1e6 * m:8.0f} us/step  ({m / ref:4.2f}x)  min {1e6 * min(v):.0f}")
    a = statistics.median(loops["pythonfmu plant, loop solved"])
    b = statistics.median(loops["pythonfmu plant, --no-feedthrough 'plant.*'"])
    print(f"  algebraic loop {{plant, controller}}: {1e6 * (a - b):.0f} us per communication "
          f"point; {stats['iterations']} iterations, {stats['evaluations']} evaluations, "
          f"{stats['jacobians']} Jacobian(s) over {stats['solves']} solves")


if __name__ == "__main__":
    main()
