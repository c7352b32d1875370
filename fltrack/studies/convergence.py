"""Co-simulation error against the communication step h.

Runs the monolithic reference once, then the co-simulation (through the FMUs by default) at
a list of steps for Gauss-Seidel and Jacobi, and reports the largest deviation of the vehicle
position from the reference on a common time grid, the fitted order p and constant C of
dev = C h^p, and the largest h that stays stable through the initial flip (bisection).
"""
import math
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..master import CoSimulation
from ..master.monolithic import monolithic_solution
from .results import Results
from .scenario import with_options

DEFAULT_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.025, 0.04, 0.05, 0.08, 0.1)
FIT_MAX_H = 0.01  # the order and constant are fitted over the asymptotic range h <= 10 ms
POSITION = ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]"]


def vehicles(system):
    """The components of a system that have a vehicle position (outputs o_world[1..3]), in
    system order: ["plant"] in the single-vehicle scenarios, ["a0_plant", ...] in formations."""
    from ..master import MasterError
    from ..master.model_info import model_info_from_fmu
    from ..ssp import read_system
    system = read_system(system) if isinstance(system, (str, Path)) else system
    names = []
    for comp in system.components:
        v = model_info_from_fmu(comp.path).variables
        if all(f"o_world[{i}]" in v and v[f"o_world[{i}]"].causality == "output" for i in (1, 2, 3)):
            names.append(comp.name)
    if not names:
        raise MasterError(f"{system.path or system.name}: no component has the outputs "
                          "o_world[1..3] (a vehicle position) to measure deviations on")
    return names


def position_columns(names):
    return [f"{n}.o_world[{i}]" for n in names for i in (1, 2, 3)]


def positions(column, names):
    """(times, vehicles, 3) array of the vehicle positions; column(name) gives one column
    (Results.__getitem__, or a monolithic reference's .column)."""
    return np.stack([np.stack([column(f"{n}.o_world[{i}]") for i in (1, 2, 3)], axis=-1)
                     for n in names], axis=1)


def max_deviation(a, b):
    """max over times and vehicles of ||a - b|| (arrays from positions())."""
    return float(np.linalg.norm(a - b, axis=-1).max())


def common_interval(steps, at_least=0.1):
    """The smallest multiple of every step that is >= at_least (exact, via fractions)."""
    fr = [Fraction(str(h)).limit_denominator(10 ** 9) for h in steps]
    lcm = fr[0]
    for f in fr[1:]:
        num = lcm.numerator * f.numerator // math.gcd(lcm.numerator, f.numerator)
        den = math.gcd(lcm.denominator, f.denominator)
        lcm = Fraction(num, den)
    k = max(1, math.ceil(Fraction(str(at_least)) / lcm))
    return float(lcm * k)


def run_cosim(scenario, h, algorithm, instances="fmu", stop=None, output_interval=None, csv_path=None,
              record=()):
    """One co-simulation run; returns (Result, Results or None)."""
    sc = with_options(scenario, step=h, algorithm=algorithm, stop=stop,
                      output_interval=output_interval or h)
    sim = CoSimulation(sc.system, sc.parameter_sets(), list(record), instances=instances)
    tmp = None
    if csv_path is None:
        tmp = tempfile.NamedTemporaryFile(suffix=".csv", delete=False)
        csv_path = tmp.name
        tmp.close()
    result = sim.run(sc.experiment, csv_path)
    res = Results(csv_path) if result.rows else None
    if tmp is not None:
        Path(csv_path).unlink(missing_ok=True)
    return result, res


def flip_stable(scenario, h, algorithm, instances="fmu", horizon=10.0):
    """True if the loop runs through [0, horizon] (the flip is over after ~2 s) at step h."""
    stop = h * math.ceil(horizon / h - 1e-9)
    result, _ = run_cosim(scenario, h, algorithm, instances, stop=stop, output_interval=h)
    return result.completed


def largest_stable_step(scenario, algorithm, h_ok, h_bad, instances="fmu", resolution=1e-3):
    """Bisection for the largest stable h in [h_ok, h_bad] (h_ok stable, h_bad not)."""
    while h_bad - h_ok > resolution:
        mid = 0.5 * (h_ok + h_bad)
        if flip_stable(scenario, mid, algorithm, instances):
            h_ok = mid
        else:
            h_bad = mid
    return h_ok, h_bad


def fit_order(hs, devs):
    """(p, C) of the least-squares fit log dev = log C + p log h."""
    if len(hs) < 2:
        return math.nan, math.nan
    p, logc = np.polyfit(np.log(hs), np.log(devs), 1)
    return float(p), float(math.exp(logc))


def study(scenario, steps=DEFAULT_STEPS, algorithms=("gauss-seidel", "jacobi"), instances="fmu",
          rtol=1e-11, bisect=True, progress=print, truth=None, fit_max_h=FIT_MAX_H, names=None):
    """The full study; returns a dict with the table, fits and stability limits.

    truth: None (the monolithic reference of the cores is computed) or (grid_dt, positions
    of every vehicle (positions()) on the grid start + k grid_dt, label), e.g. the
    coupled-ME result.  The deviation is the largest over vehicles and grid times; names:
    the vehicles (default vehicles(scenario.system); a caller that has them passes them)."""
    ex = scenario.experiment
    grid_dt = common_interval(steps)
    names = names or vehicles(scenario.system)
    if truth is None:
        grid = np.arange(ex.start, ex.stop + 0.5 * grid_dt, grid_dt)
        progress(f"monolithic reference (DOP853, rtol = atol = {rtol:g}) on a {grid_dt:g} s grid ...")
        ref = monolithic_solution(scenario.system, scenario.parameter_sets(), position_columns(names),
                        ex.start, ex.stop, grid, rtol=rtol, atol=rtol)
        ref_o = positions(ref.column, names)
        nfev, label = ref.nfev, "monolithic"
    else:
        grid_dt, ref_o, label = truth
        nfev = None
    table = {}
    for alg in algorithms:
        rows = []
        for h in sorted(steps):
            result, res = run_cosim(scenario, h, alg, instances, output_interval=grid_dt)
            row = {"algorithm": alg, "h": h, "stable": result.completed, "wall_s": result.wall_time}
            if result.completed:
                dev = max_deviation(positions(res.__getitem__, names), ref_o)
                row.update(max_dev_o=dev, dev_over_h=dev / h)
            else:
                row.update(max_dev_o=math.nan, dev_over_h=math.nan,
                           error=str(result.error).splitlines()[0])
            rows.append(row)
            progress(f"  {alg:12s} h = {h:<7g} " + (f"max|o - o_ref| = {row['max_dev_o']:.4g} m, "
                                                   f"dev/h = {row['dev_over_h']:.4g} m/s"
                                                   if row["stable"] else "UNSTABLE: " + row["error"]))
        table[alg] = rows
    fits, limits = {}, {}
    for alg, rows in table.items():
        ok = [r for r in rows if r["stable"] and r["h"] <= fit_max_h + 1e-12]
        p, C = fit_order([r["h"] for r in ok], [r["max_dev_o"] for r in ok])
        fits[alg] = {"order": p, "C_fit": C, "fit_max_h": fit_max_h,
                     "C_max": max((r["dev_over_h"] for r in ok), default=math.nan)}
        if bisect:
            stable = [r["h"] for r in rows if r["stable"]]
            unstable = [r["h"] for r in rows if not r["stable"] and (not stable or r["h"] > max(stable))]
            if stable and unstable:
                lo, hi = largest_stable_step(scenario, alg, max(stable), min(unstable), instances)
                limits[alg] = {"largest_stable_h": lo, "smallest_unstable_h": hi}
            elif stable:
                limits[alg] = {"largest_stable_h": max(stable), "smallest_unstable_h": None}
            else:
                limits[alg] = {"largest_stable_h": None, "smallest_unstable_h": min(r["h"] for r in rows)}
    return {"scenario": scenario.name, "vehicles": names, "steps": list(steps), "grid_dt": grid_dt,
            "reference": label, "reference_nfev": nfev, "table": table, "fits": fits,
            "limits": limits, "instances": instances}


def markdown(report):
    ref = report.get("reference", "monolithic")
    n = len(report.get("vehicles", ("plant",)))
    over = f", the largest of the {n} vehicles" if n > 1 else ""
    lines = [f"Scenario `{report['scenario']}`, deviation = max over a {report['grid_dt']:g} s grid "
             f"of ||o_A(cosim) - o_A({ref})||{over}.", "",
             "| algorithm | h [s] | stable | max dev [m] | dev/h [m/s] |", "|---|---|---|---|---|"]
    for alg, rows in report["table"].items():
        for r in rows:
            if r["stable"]:
                lines.append(f"| {alg} | {r['h']:g} | yes | {r['max_dev_o']:.4g} | {r['dev_over_h']:.4g} |")
            else:
                lines.append(f"| {alg} | {r['h']:g} | **no** | - | - |")
    fit_h = next(iter(report["fits"].values()), {}).get("fit_max_h", FIT_MAX_H)
    lines += ["", f"Order and constant fitted over h <= {fit_h:g} s (dev = C h^p); the largest stable h",
              "is found by bisection (1 ms) on runs of 10 s, which contain the initial flip.", "",
              "| algorithm | fitted order p | C (fit) [m/s^p] | max dev/h [m/s] | largest stable h [s] |",
              "|---|---|---|---|---|"]
    for alg, f in report["fits"].items():
        lim = report["limits"].get(alg, {})
        h_ok = lim.get("largest_stable_h")
        h_bad = lim.get("smallest_unstable_h")
        lim_s = "-" if h_ok is None else (f"{h_ok:.4g} (unstable at {h_bad:.4g})" if h_bad else f">= {h_ok:g}")
        lines.append(f"| {alg} | {f['order']:.3f} | {f['C_fit']:.4g} | {f['C_max']:.4g} | {lim_s} |")
    return "\n".join(lines) + "\n"
