"""Co-simulation error against the communication step h.

Computes a reference once, then runs the co-simulation (through the FMUs by default) at a
list of steps for Gauss-Seidel and Jacobi, and reports the largest deviation of the vehicle
position from the reference on a common time grid, the fitted order p and constant C of
dev = C h^p, and the largest h that stays stable through the initial flip (bisection).

The reference is the monolithic solution of the model cores (:func:`core_system`: fltrack's
models, and fltrack's core of the contract a foreign FMU implements) where every component
has one; otherwise (a foreign FMU that implements no fltrack block's contract) the Richardson
extrapolation of the co-simulation itself under step halving (:func:`richardson_reference`,
the math in :mod:`fltrack.studies.richardson`).
"""
import math
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..master import CoSimulation, MasterError
from ..master.model_info import model_info_from_fmu
from ..master.interrupts import raise_if_interrupted
from ..master.monolithic import monolithic_solution
# which FMU stands in for a component (fltrack's own, its contract twin) is decided in
# fltrack.master.variants; the names are re-exported here
from ..master.variants import contract_twin, core_system, is_fltrack_model, missing_core  # noqa: F401
from ..ssp import read_system
from .results import Results
from .richardson import ASYMPTOTIC_TOL, richardson
from .scenario import with_options

DEFAULT_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.025, 0.04, 0.05, 0.08, 0.1)
FIT_MAX_H = 0.01  # the order and constant are fitted over the asymptotic range h <= 10 ms
POSITION = ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]"]
#: the Richardson reference: stable runs wanted (3 fit the order, 4 check the asymptotic
#: range), and how many more halvings may be tried past unstable coarse steps
RICHARDSON_LEVELS = 4
RICHARDSON_EXTRA = 3


def vehicles(system):
    """The components of a system that have a vehicle position (outputs o_world[1..3]), in
    system order: ["plant"] in the single-vehicle scenarios, ["a0_plant", ...] in formations."""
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
    opts = sc.master_options() if instances == "fmu" else {}
    sim = CoSimulation(sc.system, sc.parameter_sets(), list(record), instances=instances, **opts)
    tmp = None
    if csv_path is None:
        tmp = tempfile.NamedTemporaryFile(suffix=".csv", delete=False)
        csv_path = tmp.name
        tmp.close()
    result = sim.run(sc.experiment, csv_path)
    try:
        res = Results(csv_path) if result.rows else None
    finally:
        if tmp is not None:
            Path(csv_path).unlink(missing_ok=True)
    raise_if_interrupted(result.error)   # a signal stops the study, not just this run
    if result.terminated is not None and result.error is None:
        # a study compares whole runs: one an FMU ended early did not run through
        result.error = result.terminated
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


def error_summary(error):
    """One line of a run's error: the master's first line and the FMU's last logged message
    (e.g. the controller's thrust singularity)."""
    lines = str(error).splitlines()
    logged = [ln.strip() for ln in lines[1:] if ln.strip().startswith("[")]
    return lines[0] + (f": {logged[-1]}" if logged else "")


def richardson_steps(h0, levels=RICHARDSON_LEVELS, extra=RICHARDSON_EXTRA):
    """Every step the Richardson reference may run: h0, h0/2, ... (levels + extra of them)."""
    return [h0 / 2 ** k for k in range(levels + extra)]


def richardson_reference(scenario, names, grid_dt, h0=None, levels=RICHARDSON_LEVELS,
                         algorithm=None, instances="fmu", progress=print, tol=ASYMPTOTIC_TOL,
                         extra=RICHARDSON_EXTRA):
    """The reference from the co-simulation itself: runs at h0 (default the scenario's step),
    h0/2, h0/4, ... with the scenario's algorithm, then the order fit and the extrapolation of
    the finest pair (fltrack.studies.richardson) over the last `levels` stable runs.  At most
    levels + extra runs: an unstable coarse step is reported and skipped, and while the last
    `levels` runs are not in the asymptotic range the halving goes on (the coarsest is
    dropped).  A step that fails after a stable coarser one ends the sequence.

    grid_dt must be a multiple of every step tried (common_interval(richardson_steps(...))).
    Returns (positions of the vehicles `names` on the grid, or None if fewer than 3 runs were
    stable; info dict, JSON-ready).  info["status"]: "ok" (asymptotic range reached), "not
    asymptotic" or "failed" (no reference); info["text"] the plain statement for reports."""
    ex = scenario.experiment
    h0 = float(h0 or ex.step)
    algorithm = algorithm or ex.algorithm
    if levels < 3:
        raise MasterError(f"the Richardson reference needs at least 3 levels (runs at h, h/2, "
                          f"h/4 to fit the order), got {levels}")
    runs, used, sols = [], [], []
    ref = fit = None
    t_all = time.perf_counter()
    progress(f"Richardson reference: the co-simulation ({algorithm}) at h = {h0:g} s and "
             f"halvings, on a {grid_dt:g} s grid ...")
    for h in richardson_steps(h0, levels, extra):
        result, res = run_cosim(scenario, h, algorithm, instances, output_interval=grid_dt)
        run = {"h": h, "stable": result.completed, "wall_s": result.wall_time}
        runs.append(run)
        if not result.completed:
            run["error"] = error_summary(result.error)
            progress(f"  h = {h:<10g} UNSTABLE: {run['error']}")
            if used:
                break     # a finer step failed after a stable one: the halving ends here
            continue
        used.append(h)
        sols.append(positions(res.__getitem__, names))
        progress(f"  h = {h:<10g} {result.wall_time:.2f} s")
        if len(used) >= levels:
            ref, fit = richardson(used[-levels:], sols[-levels:], tol)
            if fit["asymptotic"] or levels == 3:   # 3 runs cannot show the asymptotic range
                break
    if fit is None and len(used) >= 3:
        ref, fit = richardson(used, sols, tol)
    info = {"kind": "richardson", "label": "Richardson", "algorithm": algorithm, "h0": h0,
            "levels": levels, "runs": runs}
    unstable = [r for r in runs if not r["stable"]]
    if unstable:
        bad = ", ".join(f"{r['h']:g}" for r in unstable)
        info["unstable"] = f"unstable at h = {bad} s ({unstable[0]['error']})"
    if fit is None:
        info.update(status="failed", used_steps=used, wall_s=time.perf_counter() - t_all,
                    failure=f"only {len(used)} stable run(s) of the {len(runs)} tried (at least 3 "
                           f"halvings are needed to fit the order)"
                           + (f"; {info['unstable']}" if unstable else ""))
        info["text"] = f"no Richardson reference: {info['failure']}"
        progress(f"  {info['text']}")
        return None, info
    info.update(fit)
    info["used_steps"] = fit["steps"]
    info["wall_s"] = time.perf_counter() - t_all
    info["status"] = "ok" if fit["asymptotic"] else "not asymptotic"
    if not fit["asymptotic"]:
        info["note"] += (f"; {len(runs)} runs tried (at most {levels + extra}: "
                         "--richardson-h0 or --richardson-levels change the sequence)")
    if unstable:
        info["note"] += f"; {info['unstable']}"
    info["text"] = (f"Richardson extrapolation of the co-simulation ({algorithm}) at h = "
                    f"{', '.join(f'{h:g}' for h in fit['steps'])} s, fitted order p = "
                    f"{fit['order']:.3f}, estimated reference error {fit['error_estimate']:.2g} m")
    progress(f"  {info['text']}")
    progress(f"  {info['note']}")
    return ref, info


def fit_order(hs, devs):
    """(p, C) of the least-squares fit log dev = log C + p log h."""
    if len(hs) < 2:
        return math.nan, math.nan
    p, logc = np.polyfit(np.log(hs), np.log(devs), 1)
    return float(p), float(math.exp(logc))


def study(scenario, steps=DEFAULT_STEPS, algorithms=("gauss-seidel", "jacobi"), instances="fmu",
          rtol=1e-11, bisect=True, progress=print, truth=None, fit_max_h=FIT_MAX_H, names=None,
          reference="auto", levels=RICHARDSON_LEVELS, h0=None):
    """The full study; returns a dict with the table, fits and stability limits.

    truth: None (a reference is computed, see below) or (grid_dt, positions of every vehicle
    (positions()) on the grid start + k grid_dt, reference), e.g. the coupled-ME result;
    reference a label or a dict with at least "label" (reported as given).  The deviation is
    the largest over vehicles and grid times; names: the vehicles (default
    vehicles(scenario.system); a caller that has them passes them).

    Without truth, reference chooses: "monolithic" (the cores' monolithic solution, MasterError
    if some component has no core), "richardson" (the co-simulation's own Richardson
    extrapolation from h0 (default the scenario's step) and `levels` halvings) or "auto" (the
    monolithic solution where every component has a core, else Richardson).  The report's
    "reference" says which, and why."""
    ex = scenario.experiment
    grid_dt = common_interval(steps)
    names = names or vehicles(scenario.system_def())
    nfev = None
    if truth is None:
        if reference not in ("auto", "monolithic", "richardson"):
            raise MasterError(f"reference must be 'auto', 'monolithic' or 'richardson', not "
                              f"{reference!r}")
        why = missing_core(scenario.system_def()) if reference != "richardson" else None
        if reference == "monolithic" and why:
            raise MasterError(f"no monolithic reference: {why}")
        if reference == "richardson" or why:
            h0 = float(h0 or ex.step)
            grid_dt = common_interval(list(steps) + richardson_steps(h0, levels))
            ref_o, ref_info = richardson_reference(scenario, names, grid_dt, h0, levels,
                                                   instances=instances, progress=progress)
            ref_info["reason"] = ("--reference richardson was given" if reference == "richardson"
                                  else why)
            if ref_o is None:
                return {"scenario": scenario.name, "vehicles": names, "steps": list(steps),
                        "grid_dt": grid_dt, "reference": ref_info, "reference_nfev": None,
                        "table": {}, "fits": {}, "limits": {}, "instances": instances}
        else:
            notes = []
            system = core_system(scenario.system_def(), notes)
            grid = np.arange(ex.start, ex.stop + 0.5 * grid_dt, grid_dt)
            progress(f"monolithic reference (DOP853, rtol = atol = {rtol:g}) on a {grid_dt:g} s grid ...")
            for n in notes:
                progress(f"  {n}")
            ref = monolithic_solution(system, scenario.parameter_sets(), position_columns(names),
                                      ex.start, ex.stop, grid, rtol=rtol, atol=rtol)
            ref_o = positions(ref.column, names)
            nfev = ref.nfev
            ref_info = {"kind": "monolithic", "label": "monolithic", "substitutions": notes,
                        "text": f"the monolithic solution of the model cores (DOP853, rtol = "
                                f"atol = {rtol:g})",
                        "reason": "every component is one of fltrack's models or implements "
                                  "one's contract"}
    else:
        grid_dt, ref_o, ref_info = truth
        if isinstance(ref_info, str):
            ref_info = {"label": ref_info}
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
                           error=error_summary(result.error))
            rows.append(row)
            progress(f"  {alg:12s} h = {h:<7g} " + (f"max|o - o_ref| = {row['max_dev_o']:.4g} m, "
                                                   f"dev/h = {row['dev_over_h']:.4g} m/s"
                                                   if row["stable"] else "UNSTABLE: " + row["error"]))
        table[alg] = rows
    devs = [r["max_dev_o"] for rows in table.values() for r in rows if r["stable"]]
    if ref_info.get("kind") == "richardson" and devs and min(devs) > 0:
        # is the reference good enough for the smallest deviation measured against it?
        ref_info["error_over_smallest_dev"] = ref_info["error_estimate"] / min(devs)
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
            "reference": ref_info, "reference_nfev": nfev, "table": table, "fits": fits,
            "limits": limits, "instances": instances}


#: a Richardson reference whose estimated error exceeds this share of the smallest deviation
#: measured against it is flagged in the reports
REFERENCE_ERROR_SHARE = 0.1


def md_text(lines):
    """The lines as one markdown text: no runs of blank lines, one final newline."""
    out = []
    for ln in lines:
        if ln == "" and (not out or out[-1] == ""):
            continue
        out.append(ln)
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n"


def reference_label(report):
    ref = report.get("reference", "monolithic")
    return ref.get("label", "reference") if isinstance(ref, dict) else ref


def richardson_lines(ref):
    """Markdown lines describing a Richardson reference (runs, orders, the asymptotic range,
    its error against the deviations measured)."""
    lines = ["| h [s] | stable | d_k: max dist. to h/2 [m] | d_k/d_k+1 | observed order | "
             "wall [s] |", "|---|---|---|---|---|---|"]
    used = ref.get("used_steps", [])
    d, ratios, orders = ref.get("differences", []), ref.get("ratios", []), ref.get("orders", [])
    for r in ref["runs"]:
        if not r["stable"]:
            lines.append(f"| {r['h']:g} | **no**: {r['error']} | - | - | - | {r['wall_s']:.2f} |")
            continue
        if r["h"] not in used:
            lines.append(f"| {r['h']:g} | yes (not used) | - | - | - | {r['wall_s']:.2f} |")
            continue
        k = used.index(r["h"])

        def cell(xs, fmt):
            return format(xs[k], fmt) if k < len(xs) else "-"
        lines.append(f"| {r['h']:g} | yes | {cell(d, '.4g')} | {cell(ratios, '.4g')} | "
                     f"{cell(orders, '.3f')} | {r['wall_s']:.2f} |")
    lines.append("")
    if ref["status"] == "failed":
        lines.append(f"**No reference**: {ref['failure']}.")
        return lines
    lines.append(f"o* = o(h_fine) + (o(h_fine) - o(2 h_fine)) / (2^p - 1) with h_fine = "
                 f"{used[-1]:g} s and p = {ref['order']:.4f}; estimated error of o* "
                 f"{ref['error_estimate']:.3g} m (its distance to the extrapolation one level "
                 f"coarser: an upper estimate if the next term is of order p + 1); leading "
                 f"constant "
                 f"C = {ref['C']:.4g} m/s^p, estimated error of the finest run "
                 f"{ref['fine_error']:.3g} m.")
    lines += ["", ("" if ref["status"] == "ok" else "**Warning**: ") + ref["note"] + "."]
    share = ref.get("error_over_smallest_dev")
    if share is not None:
        lines += ["", f"Estimated reference error / smallest deviation in the table = "
                      f"{share:.2g}" + (f" (above {REFERENCE_ERROR_SHARE:g}: the reference is not "
                                        "accurate enough for the smallest steps)"
                                        if share > REFERENCE_ERROR_SHARE else ".")]
    return lines


def reference_statement(ref):
    """One plain sentence: which reference, and why."""
    if not isinstance(ref, dict):
        return f"Reference: {ref}."
    return f"Reference: **{ref.get('text', ref.get('label'))}**" + (
        f", because {ref['reason']}." if ref.get("reason") else ".")


def markdown(report):
    ref = report.get("reference", "monolithic")
    label = reference_label(report)
    n = len(report.get("vehicles", ("plant",)))
    over = f", the largest of the {n} vehicles" if n > 1 else ""
    lines = [f"Scenario `{report['scenario']}`.  {reference_statement(ref)}", ""]
    if isinstance(ref, dict):
        lines += [f"* {n}" for n in ref.get("substitutions", [])] + [""]
    if isinstance(ref, dict) and ref.get("kind") == "richardson":
        lines += richardson_lines(ref) + [""]
        if ref["status"] == "failed":
            return md_text(lines)
    lines += [f"Deviation = max over a {report['grid_dt']:g} s grid "
              f"of ||o_A(cosim) - o_A({label})||{over}.", "",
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
    return md_text(lines)
