"""Verification of a co-simulation against model exchange (``fltrack verify SCENARIO``).

1. The coupled-ME reference: the scenario's system with every component that has no Model
   Exchange interface replaced by its ME variant -- fltrack's FMI 3.0 FMU of the same block
   (``fmus/fmi3/<file>`` beside ``fmus/<file>``); components that have ME (a plant from
   another tool, say) stay -- integrated together by :mod:`fltrack.master.model_exchange`.
2. The check of that reference: where every component has an in-process model core, the
   monolithic reference of the cores (:mod:`fltrack.master.monolithic`, same method and
   tolerances) must agree with it to within 1e-6 m on the vehicle positions: the same
   equations through the FMI layer and through direct calls.
3. The co-simulation (the scenario's own FMUs) at a list of communication steps, Gauss-Seidel
   and Jacobi: deviation of the vehicle position from the coupled-ME reference against h,
   with the fitted order and constant of dev = C h^p.
"""
from copy import deepcopy
from pathlib import Path

from .convergence import (common_interval, max_deviation, position_columns, positions, study,
                          vehicles)
from .. import blocks
from ..master import MasterError, MeExperiment, ModelExchange
from ..master.instances import core_for
from ..master.model_info import model_info_from_fmu
from ..ssp import read_system
from .results import Results

VERIFY_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02)
FIT_MAX_H = 0.005     # fitted over the asymptotic range (docs/verification.md)
ME_VS_MONOLITHIC = 1e-6   # m, the check of step 2


def me_variant(system, notes=None):
    """A copy of the system whose components all have Model Exchange (see module doc)."""
    system = read_system(system) if isinstance(system, (str, Path)) else deepcopy(system)
    for comp in system.components:
        info = model_info_from_fmu(comp.path)
        if info.can_me:
            continue
        alt = Path(comp.path).parent / "fmi3" / Path(comp.path).name
        if not alt.is_file():
            raise MasterError(f"component '{comp.name}': {comp.path} has no Model Exchange "
                              f"interface and there is no {alt} (run 'fltrack build')",
                              component=comp.name)
        alt_info = model_info_from_fmu(alt)
        if not alt_info.can_me:
            raise MasterError(f"component '{comp.name}': {alt} has no Model Exchange interface",
                              component=comp.name)
        if notes is not None:
            notes.append(f"{comp.name}: {comp.path} (FMI {info.fmi_version}, CS only) -> {alt} "
                         f"(FMI {alt_info.fmi_version}, ME)")
        comp.path = alt
    return system


def run_me(scenario, grid_dt, out_csv, method="DOP853", rtol=1e-10, atol=1e-10, record=(),
           notes=None):
    """The coupled-ME run of a scenario on the grid; returns (Result, Results)."""
    ex = scenario.experiment
    me = ModelExchange(me_variant(scenario.system, notes), scenario.parameter_sets(), list(record))
    result = me.run(MeExperiment(ex.start, ex.stop, grid_dt, method, rtol, atol), out_csv)
    if result.error is not None:
        raise result.error
    return result, Results(out_csv)


def contract_twin(path):
    """The name of the fltrack block whose interface contract an FMU implements (same
    variable names, causalities and units), or None."""
    info = model_info_from_fmu(path)
    for block in blocks.BLOCKS:
        iface = block.interface
        if all(v.name in info.variables and info.variables[v.name].causality == v.causality
               and (info.variables[v.name].unit or "") == (v.unit or "") for v in iface.variables):
            return block.name
    return None


def core_system(system, notes=None):
    """A copy of the system in which a component that is not one of fltrack's models (a
    plant from another tool) is replaced by fltrack's model of the same contract, so that
    the monolithic reference of the cores can be built; None if some component has no twin."""
    system = read_system(system) if isinstance(system, (str, Path)) else deepcopy(system)
    for comp in system.components:
        try:
            core_for(comp.path)
            continue
        except MasterError:
            pass
        block = contract_twin(comp.path)
        if block is None:
            return None
        twin = blocks.FMU_DIR / f"{block}.fmu"
        if notes is not None:
            notes.append(f"{comp.name}: {Path(comp.path).name} is not an fltrack model; its "
                         f"contract is fltrack_{block}'s, so the reference uses that core")
        comp.path = twin
    return system


def monolithic_check(scenario, grid, o_me, method, rtol, atol, notes=None, names=("plant",)):
    """(max over vehicles and grid of ||o_me - o_monolithic||, nfev), or (None, reason) if
    some component has no in-process core and no fltrack twin.  o_me: positions() of the
    vehicles names."""
    from ..master.monolithic import monolithic_solution
    system = core_system(scenario.system, notes)
    if system is None:
        return None, "a component is neither an fltrack model nor implements one's contract"
    ref = monolithic_solution(system, scenario.parameter_sets(), position_columns(names), grid[0],
                    grid[-1], grid, rtol=rtol, atol=atol, method=method)
    return max_deviation(o_me, positions(ref.column, names)), ref.nfev


def verify(scenario, steps=VERIFY_STEPS, algorithms=("gauss-seidel", "jacobi"), method="DOP853",
           rtol=1e-10, atol=1e-10, out_dir=None, progress=print, fit_max_h=FIT_MAX_H):
    """The whole verification; returns a report dict (also the coupled-ME CSV in out_dir)."""
    import tempfile
    import time
    grid_dt = common_interval(steps)
    out_dir = Path(out_dir or tempfile.mkdtemp(prefix="fltrack-verify-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    notes = []
    progress(f"coupled model exchange ({method}, rtol = {rtol:g}, atol = {atol:g}) on a "
             f"{grid_dt:g} s grid ...")
    t0 = time.perf_counter()
    me_result, me_res = run_me(scenario, grid_dt, out_dir / "model_exchange.csv", method, rtol,
                               atol, notes=notes)
    me_wall = time.perf_counter() - t0
    for n in notes:
        progress(f"  {n}")
    progress(f"  {me_result.steps} solver steps, {me_result.stats['nfev']} evaluations, "
             f"{me_wall:.2f} s (with loading)")
    names = vehicles(scenario.system)
    o_me = positions(me_res.__getitem__, names)
    grid = me_res.time
    progress("monolithic reference of the cores, same method and tolerances ...")
    t0 = time.perf_counter()
    twin_notes = []
    diff, info = monolithic_check(scenario, grid, o_me, method, rtol, atol, twin_notes, names)
    mono_wall = time.perf_counter() - t0
    for n in twin_notes:
        progress(f"  {n}")
    if diff is None:
        progress(f"  skipped: {info}")
        check = {"status": "skipped", "reason": info}
    else:
        ok = diff <= ME_VS_MONOLITHIC
        progress(f"  max ||o_ME - o_monolithic|| = {diff:.3g} m "
                 f"({'OK' if ok else 'FAILED'}: bound {ME_VS_MONOLITHIC:g} m), {mono_wall:.2f} s")
        check = {"status": "ok" if ok else "failed", "max_diff_m": diff, "bound_m": ME_VS_MONOLITHIC,
                 "nfev": info, "wall_s": mono_wall, "substitutions": twin_notes}
    report = study(scenario, steps, algorithms, bisect=False, progress=progress,
                   truth=(grid_dt, o_me, "ME"), fit_max_h=fit_max_h, names=names)
    report.update(model_exchange={"csv": str(out_dir / "model_exchange.csv"), "method": method,
                                  "rtol": rtol, "atol": atol, "steps": me_result.steps,
                                  "nfev": me_result.stats["nfev"], "wall_s": me_wall,
                                  "run_s": me_result.wall_time, "substitutions": notes},
                  monolithic_check=check)
    return report


def markdown(report):
    me, chk = report["model_exchange"], report["monolithic_check"]
    lines = [f"Scenario `{report['scenario']}`.  Coupled model exchange: {me['method']}, "
             f"rtol = {me['rtol']:g}, atol = {me['atol']:g}; {me['steps']} solver steps, "
             f"{me['nfev']} right-hand-side evaluations, {me['wall_s']:.2f} s wall with loading.",
             ""]
    lines += [f"* {n}" for n in me["substitutions"]]
    if chk["status"] == "skipped":
        lines += ["", f"Monolithic check skipped: {chk['reason']}."]
    else:
        lines += ["", f"Coupled ME against the monolithic reference of the cores (same method and "
                      f"tolerances): max ||o_ME - o_mono|| = {chk['max_diff_m']:.3g} m, bound "
                      f"{chk['bound_m']:g} m: **{chk['status']}**."]
        lines += [f"* {n}" for n in chk.get("substitutions", [])]
    n = len(report.get("vehicles", ("plant",)))
    over = f" (the largest of the {n} vehicles)" if n > 1 else ""
    lines += ["", f"Co-simulation deviation = max over a {report['grid_dt']:g} s grid of "
                  f"||o_A(cosim) - o_A(ME)||{over}:", "",
              "| algorithm | h [s] | stable | max dev [m] | dev/h [m/s] | wall [s] |",
              "|---|---|---|---|---|---|"]
    for alg, rows in report["table"].items():
        for r in rows:
            if r["stable"]:
                lines.append(f"| {alg} | {r['h']:g} | yes | {r['max_dev_o']:.4g} | "
                             f"{r['dev_over_h']:.4g} | {r['wall_s']:.2f} |")
            else:
                lines.append(f"| {alg} | {r['h']:g} | **no** | - | - | {r['wall_s']:.2f} |")
    lines += ["", "| algorithm | fitted order p | C [m/s^p] | fitted over |", "|---|---|---|---|"]
    for alg, f in report["fits"].items():
        lines.append(f"| {alg} | {f['order']:.3f} | {f['C_fit']:.4g} | h <= {f['fit_max_h']:g} s |")
    return "\n".join(lines) + "\n"
