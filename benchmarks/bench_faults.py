"""Benchmark: what isolation costs, and what untrusted files cost before they are refused.

1. Isolation (each FMU in a worker process, ``--isolate``): the stepping wall time per
   communication step of case (iii) (three pythonfmu FMUs), in-process and isolated, and
   of the two small C fixtures of system_tests (faulty -> gain), whose own work is nearly
   nothing, so the difference is the round trip.  The per-step figure is the difference of
   two runs of different length (2 s and 12 s of simulated time) divided by the extra steps,
   which takes out the start of the workers (measured separately: the shorter run's wall
   time minus its steps at the per-step cost).  Repetitions interleaved, medians.
2. Reading systems of many components: an SSD of N gain components in a chain, written to a
   file, then ``read_system`` and ``CoSimulation(...)`` (model descriptions, wiring check,
   feedthrough order) timed for N = 2,000 and 32,000.
3. A model description declaring 10^6 variables: peak RSS of a fresh process that asks for
   its ModelInfo (``model_info_from_fmu``), and how it ends.

Usage: python benchmarks/bench_faults.py [--repeat N] [--part isolation|ssd|limits]
       [--sizes N ...] [--no-cosim]
Run it with PYTHONPATH pointing at another checkout to measure that code (parts 2 and 3).
"""
import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHORT, LONG = 2.0, 12.0


def machine():
    from bench_paper_run import machine as m
    return m()


def _per_step(run):
    """(seconds per step, seconds of start-up) from run(stop) -> (wall, steps)."""
    w1, n1 = run(SHORT)
    w2, n2 = run(LONG)
    per = (w2 - w1) / (n2 - n1)
    return per, w1 - n1 * per


def isolation(repeat):
    from fltrack.master import CoSimulation, Experiment
    from fltrack.ssp import ComponentDef, Connection, SystemDef
    from fltrack.studies.scenario import load_scenario, with_options
    from fltrack.testing import build_fixture
    tmp = Path(tempfile.mkdtemp(prefix="fltrack-bench-faults-"))
    fixtures = ROOT / "system_tests" / "fixtures"
    faulty, gain = build_fixture(fixtures / "faulty", tmp), build_fixture(fixtures / "gain", tmp)
    small = SystemDef("small", [ComponentDef("f", "faulty.fmu", faulty),
                                ComponentDef("g", "gain.fmu", gain)],
                      [Connection("f", "y", "g", "u")])

    def case_iii(isolate):
        def run(stop):
            sc = with_options(load_scenario("case_iii"), stop=stop)
            sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record, isolate=isolate)
            t0 = time.perf_counter()
            res = sim.run(sc.experiment, tmp / "case_iii.csv")
            assert res.completed, res.error
            return time.perf_counter() - t0, res.steps
        return run

    def fixtures_run(isolate):
        def run(stop):
            sim = CoSimulation(small, record=["f.y", "g.y"], isolate=isolate)
            t0 = time.perf_counter()
            res = sim.run(Experiment(0.0, stop, 0.001, 0.01), tmp / "small.csv")
            assert res.completed, res.error
            return time.perf_counter() - t0, res.steps
        return run

    cases = {"case (iii), in-process": case_iii(False), "case (iii), isolated": case_iii(True),
             "faulty -> gain (C), in-process": fixtures_run(False),
             "faulty -> gain (C), isolated": fixtures_run(True)}
    got = {k: [] for k in cases}
    for _ in range(repeat):
        for name, run in cases.items():
            got[name].append(_per_step(run))
    print(f"\n## Isolation: stepping cost per communication step ({repeat} repetitions, median)")
    print("| system | per step | start (workers, instantiation) |\n|---|---|---|")
    med = {}
    for name, values in got.items():
        per = statistics.median(v[0] for v in values)
        start = statistics.median(v[1] for v in values)
        med[name] = per
        print(f"| {name} | {per * 1e6:.0f} µs | {start:.2f} s |")
    for what, n in (("case (iii)", 3), ("faulty -> gain (C)", 2)):
        extra = med[f"{what}, isolated"] - med[f"{what}, in-process"]
        print(f"{what}: isolated / in-process = {med[f'{what}, isolated'] / med[f'{what}, in-process']:.2f}, "
              f"+{extra * 1e6:.0f} µs per step = {extra * 1e6 / n:.0f} µs per component and step")


def chain_ssd(folder, n, gain):
    from fltrack.ssp import ComponentDef, Connection, SystemDef, ssd_bytes
    comps = [ComponentDef(f"g{i}", "gain.fmu", gain) for i in range(n)]
    cons = [Connection(f"g{i}", "y", f"g{i + 1}", "u") for i in range(n - 1)]
    path = folder / f"chain{n}" / "SystemStructure.ssd"
    path.parent.mkdir(parents=True, exist_ok=True)
    (path.parent / "gain.fmu").write_bytes(gain.read_bytes())
    path.write_bytes(ssd_bytes(SystemDef(f"chain{n}", comps, cons)))
    return path


def ssd(sizes=(2000, 32000), cosim=True):
    from fltrack.master import CoSimulation
    from fltrack.ssp import read_system
    from fltrack.testing import build_fixture
    tmp = Path(tempfile.mkdtemp(prefix="fltrack-bench-ssd-"))
    gain = build_fixture(ROOT / "system_tests" / "fixtures" / "gain", tmp)
    print("\n## Reading a system of N components (a chain of gain FMUs)")
    print("| N | SSD size | read_system | CoSimulation(...) (model descriptions, checks, order) |")
    print("|---|---|---|---|")
    for n in sizes:
        path = chain_ssd(tmp, n, gain)
        t0 = time.perf_counter()
        read_system(path)
        t_read = time.perf_counter() - t0
        t_sim = "not run"
        if cosim:
            t0 = time.perf_counter()
            CoSimulation(path)
            t_sim = f"{time.perf_counter() - t0:.2f} s"
        print(f"| {n} | {path.stat().st_size / 2 ** 20:.1f} MB | {t_read:.2f} s | {t_sim} |")


# peak RSS from VmHWM: getrusage's ru_maxrss survives execve (it would report the parent's)
PROBE = """
import sys
from fltrack.master.model_info import model_info_from_fmu
try:
    info = model_info_from_fmu(sys.argv[1])
    outcome = f"read: {len(info.variables)} variables"
except Exception as exc:
    outcome = f"{type(exc).__name__}: {exc}"
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
print(hwm, outcome)
"""


def limits(n=1_000_000):
    import zipfile
    tmp = Path(tempfile.mkdtemp(prefix="fltrack-bench-limits-"))
    path = tmp / "big.fmu"
    body = "".join(f'<ScalarVariable name="v{i}" valueReference="{i}" causality="output">'
                   '<Real/></ScalarVariable>' for i in range(n))
    md = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" guid="x">'
          f'<CoSimulation modelIdentifier="m"/><ModelVariables>{body}</ModelVariables>'
          '<ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", md)
    print(f"\n## A model description of {n} variables ({len(md) / 2 ** 20:.0f} MB of XML, "
          f"{path.stat().st_size / 2 ** 20:.1f} MB FMU)")
    for env in ({}, {"FLTRACK_MAX_MODEL_DESCRIPTION_MB": "1000"},
                {"FLTRACK_MAX_MODEL_DESCRIPTION_MB": "1000", "FLTRACK_MAX_VARIABLES": "2000000"}):
        import os
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", PROBE, str(path)], capture_output=True,
                             text=True, env={**os.environ, **env}).stdout.strip()
        wall = time.perf_counter() - t0
        rss, _, outcome = out.partition(" ")
        print(f"- limits {env or 'default'}: peak RSS {int(rss) / 1024:.0f} MB, {wall:.1f} s: "
              f"{outcome[:160]}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--part", choices=("isolation", "ssd", "limits"))
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 32000],
                    help="part ssd: numbers of components")
    ap.add_argument("--no-cosim", action="store_true", help="part ssd: read_system only")
    args = ap.parse_args()
    print(machine())
    if args.part in (None, "isolation"):
        isolation(args.repeat)
    if args.part in (None, "ssd"):
        ssd(args.sizes, not args.no_cosim)
    if args.part in (None, "limits"):
        limits()


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main()
