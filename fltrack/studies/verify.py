"""Verification of a co-simulation against a reference (``fltrack verify SCENARIO``).

1. The reference (``reference="auto"``, the default, picks the first that can be built):
   * **coupled model exchange**: the scenario's system with every component that has no Model
     Exchange interface replaced by its ME variant -- fltrack's FMI 3.0 FMU of the same block
     (``fmus/fmi3/<file>`` beside ``fmus/<file>``), which exists for fltrack's own FMUs only;
     components that have ME (a plant from another tool, say) stay -- integrated together by
     :mod:`fltrack.master.model_exchange`;
   * **Richardson extrapolation of the co-simulation** where some component has neither ME
     nor such a twin (a user's CS-only FMU): the co-simulation itself at h, h/2, h/4, ...
     with the scenario's algorithm, the order fitted from successive differences and the
     finest pair extrapolated (:func:`fltrack.studies.convergence.richardson_reference`,
     the math in :mod:`fltrack.studies.richardson`), with its own error estimate; the
     asymptotic range is required (reported if not reached).  ``reference="richardson"``
     forces it; then the coupled-ME reference, where it can be built, is computed as well
     and the two are compared.
2. The check of the coupled-ME reference: where every component has an in-process model
   core (or implements an fltrack block's contract), the monolithic reference of the cores
   (:mod:`fltrack.master.monolithic`, same method and tolerances) must agree with it to within
   1e-6 m on the vehicle positions: the same equations through the FMI layer and through
   direct calls.  Otherwise, and without a coupled-ME result, it is reported as skipped, with
   the reason.
3. The co-simulation (the scenario's own FMUs) at a list of communication steps, Gauss-Seidel
   and Jacobi: deviation of the vehicle position from the reference against h, with the
   fitted order and constant of dev = C h^p.
"""
from pathlib import Path

from .convergence import (RICHARDSON_LEVELS, common_interval, max_deviation,  # noqa: F401
                          md_text, position_columns, positions, reference_statement,
                          richardson_lines, richardson_reference, richardson_steps, study,
                          vehicles)
from ..master import MasterError, MeExperiment, ModelExchange
from ..master.interrupts import Interrupted
# which FMU a component loads (its ME variant, fltrack's own, its contract twin) is decided
# in fltrack.master.variants; the names are re-exported here, where tests import them
from ..master.variants import (contract_twin, core_system, is_fltrack_model,  # noqa: F401
                               me_twin, me_variant, missing_core, missing_me)
from .results import Results

VERIFY_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02)
FIT_MAX_H = 0.005     # fitted over the asymptotic range (docs/verification.md)
ME_VS_MONOLITHIC = 1e-6   # m, the check of step 2
REFERENCES = ("auto", "me", "richardson")


def run_me(scenario, grid_dt, out_csv, method="DOP853", rtol=1e-10, atol=1e-10, record=(),
           notes=None, jacobian="auto"):
    """The coupled-ME run of a scenario on the grid; returns (Result, Results)."""
    ex = scenario.experiment
    me = ModelExchange(me_variant(scenario.system_def(), notes), scenario.parameter_sets(), list(record),
                       **scenario.master_options(model_exchange=True))
    result = me.run(MeExperiment(ex.start, ex.stop, grid_dt, method, rtol, atol,
                                 jacobian=jacobian), out_csv)
    if result.error is not None:
        raise result.error
    if result.terminated is not None:   # the reference must cover the whole run
        raise MasterError(f"the coupled-ME reference cannot verify the run: "
                          f"{result.terminated.reason}", component=result.terminated.component,
                          time=result.terminated.time, log=result.terminated.log)
    return result, Results(out_csv)


def monolithic_check(scenario, grid, o_me, method, rtol, atol, notes=None, names=("plant",)):
    """(max over vehicles and grid of ||o_me - o_monolithic||, nfev), or (None, reason) if
    some component has no in-process core and no fltrack twin.  o_me: positions() of the
    vehicles names."""
    from ..master.monolithic import monolithic_solution
    system = core_system(scenario.system_def(), notes)
    if system is None:
        return None, missing_core(scenario.system_def())
    ref = monolithic_solution(system, scenario.parameter_sets(), position_columns(names), grid[0],
                    grid[-1], grid, rtol=rtol, atol=atol, method=method)
    return max_deviation(o_me, positions(ref.column, names)), ref.nfev


def assumed_inert(scenario, progress=print) -> dict:
    """{component: {extension: status}} of the optional extensions the scenario's FMUs lack
    (fltrack.master.optional, the decision every master makes), each said once; refused
    there (MasterError) where the scenario uses one."""
    from ..master.optional import effective_system
    from ..master.system import model_infos, read_with_parameters
    sysdef, params = read_with_parameters(scenario.system_def(), scenario.parameter_sets())
    eff = effective_system(sysdef, model_infos(sysdef), params, scenario.record)
    for note in eff.notes:
        progress(f"  {note}")
    return eff.extensions


def verify(scenario, steps=VERIFY_STEPS, algorithms=("gauss-seidel", "jacobi"), method="DOP853",
           rtol=1e-10, atol=1e-10, out_dir=None, progress=print, fit_max_h=FIT_MAX_H,
           reference="auto", levels=RICHARDSON_LEVELS, h0=None, jacobian="auto"):
    """The whole verification; returns a report dict (also the coupled-ME CSV in out_dir).

    jacobian: the coupled-ME run's Jacobian for an implicit method (jacobian.JACOBIANS).
    reference: "auto" (coupled ME where it can be built, else Richardson), "me" or
    "richardson"; levels, h0: the Richardson reference's stable runs and first step (default
    the scenario's step).  report["reference"] says which reference was used, and why;
    report["ok"] is False if the monolithic check failed or the Richardson reference was not
    built or is not in the asymptotic range."""
    import tempfile
    if reference not in REFERENCES:
        raise MasterError(f"reference must be one of {', '.join(REFERENCES)}, not {reference!r}")
    out_dir = Path(out_dir or tempfile.mkdtemp(prefix="fltrack-verify-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    names = vehicles(scenario.system_def())
    extensions = assumed_inert(scenario, progress)
    why_not_me = missing_me(scenario.system_def())
    if reference == "me" and why_not_me:
        raise MasterError(f"no coupled-ME reference: {why_not_me}")
    use_me = reference == "me" or (reference == "auto" and why_not_me is None)
    if use_me:
        grid_dt = common_interval(steps)
        ref_info = {"kind": "model_exchange", "label": "ME",
                    "text": f"coupled model exchange ({method}, rtol = {rtol:g}, atol = {atol:g})",
                    "reason": ("--reference me was given" if reference == "me" else
                               "every component has a Model Exchange interface (its own, or "
                               "that of fltrack's FMI 3.0 twin)")}
        progress(f"reference: coupled model exchange, because {ref_info['reason']}")
    else:
        h0 = float(h0 or scenario.experiment.step)
        grid_dt = common_interval(list(steps) + richardson_steps(h0, levels))
        reason = "--reference richardson was given" if reference == "richardson" else why_not_me
        progress(f"reference: Richardson extrapolation of the co-simulation, because {reason}")
        o_ref, ref_info = richardson_reference(scenario, names, grid_dt, h0, levels,
                                               progress=progress)
        ref_info["reason"] = reason
    me_report, o_me, check = None, None, None
    if why_not_me is None and use_me:
        me_report, o_me, check = _me_and_check(scenario, grid_dt, out_dir, method, rtol, atol,
                                               names, progress, jacobian)
    elif why_not_me is None:
        try:      # the cross-check of a forced Richardson reference
            me_report, o_me, check = _me_and_check(scenario, grid_dt, out_dir, method, rtol,
                                                   atol, names, progress, jacobian)
        except Interrupted:
            raise
        except MasterError as exc:
            check = {"status": "skipped", "reason": f"the coupled-ME run failed: "
                                                    f"{str(exc).splitlines()[0]}"}
            progress(f"monolithic check skipped: {check['reason']}")
    else:
        check = {"status": "skipped",
                 "reason": f"there is no coupled-ME result to check ({why_not_me})"}
        progress(f"monolithic check skipped: {check['reason']}")
    if use_me:
        o_ref = o_me
    elif o_me is not None and o_ref is not None:
        diff = max_deviation(o_ref, o_me)
        ref_info["vs_model_exchange"] = {
            "max_diff_m": diff, "over_error_estimate": diff / ref_info["error_estimate"]
            if ref_info["error_estimate"] > 0 else None}
        progress(f"  Richardson reference against the coupled-ME reference: max ||o* - o_ME|| = "
                 f"{diff:.3g} m (estimated reference error {ref_info['error_estimate']:.3g} m)")
    if o_ref is None:      # the Richardson reference could not be built: no table
        report = {"scenario": scenario.name, "vehicles": names, "steps": list(steps),
                  "grid_dt": grid_dt, "reference_nfev": None, "table": {}, "fits": {},
                  "limits": {}, "instances": "fmu"}
    else:
        report = study(scenario, steps, algorithms, bisect=False, progress=progress,
                       truth=(grid_dt, o_ref, ref_info), fit_max_h=fit_max_h, names=names)
    report.update(reference=ref_info, model_exchange=me_report, monolithic_check=check)
    if extensions:
        report["extensions"] = extensions
    report["ok"] = check["status"] != "failed" and ref_info.get("status", "ok") == "ok"
    return report


def _me_and_check(scenario, grid_dt, out_dir, method, rtol, atol, names, progress,
                  jacobian="auto"):
    """The coupled-ME run and its monolithic check: (model_exchange report, positions,
    monolithic_check report)."""
    import time
    notes = []
    progress(f"coupled model exchange ({method}, rtol = {rtol:g}, atol = {atol:g}) on a "
             f"{grid_dt:g} s grid ...")
    t0 = time.perf_counter()
    me_result, me_res = run_me(scenario, grid_dt, out_dir / "model_exchange.csv", method, rtol,
                               atol, notes=notes, jacobian=jacobian)
    me_wall = time.perf_counter() - t0
    for n in notes:
        progress(f"  {n}")
    st = me_result.stats
    jac = (f", Jacobian {st['jacobian']}: {st['njev']} Jacobians, {st['nlu']} LU"
           if st["jacobian"] else "")
    progress(f"  {me_result.steps} solver steps, {st['nfev']} evaluations{jac}, "
             f"{me_wall:.2f} s (with loading)")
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
    me_report = {"csv": str(out_dir / "model_exchange.csv"), "method": method, "rtol": rtol,
                 "atol": atol, "steps": me_result.steps, "nfev": me_result.stats["nfev"],
                 "jacobian": st["jacobian"], "njev": st["njev"], "nlu": st["nlu"],
                 "wall_s": me_wall, "run_s": me_result.wall_time, "substitutions": notes}
    return me_report, o_me, check


def markdown(report):
    me, chk, ref = report["model_exchange"], report["monolithic_check"], report["reference"]
    lines = [f"Scenario `{report['scenario']}`.  {reference_statement(ref)}", ""]
    if ref["kind"] == "richardson":
        lines += richardson_lines(ref) + [""]
        vs = ref.get("vs_model_exchange")
        if vs:
            over = vs["over_error_estimate"]
            lines += [f"Richardson reference against the coupled-ME reference: max ||o* - o_ME|| "
                      f"= {vs['max_diff_m']:.3g} m" + (f" ({over:.2g} times its estimated error)"
                                                        if over is not None else "") + ".", ""]
    if me is not None:
        lines += [f"Coupled model exchange: {me['method']}, rtol = {me['rtol']:g}, atol = "
                  f"{me['atol']:g}; {me['steps']} solver steps, {me['nfev']} right-hand-side "
                  f"evaluations" + (f", Jacobian {me['jacobian']}: {me['njev']} Jacobians, "
                                    f"{me['nlu']} LU decompositions" if me.get("jacobian")
                                    else "") + f", {me['wall_s']:.2f} s wall with loading.", ""]
        lines += [f"* {n}" for n in me["substitutions"]]
    if chk["status"] == "skipped":
        lines += ["", f"Monolithic check skipped: {chk['reason']}."]
    else:
        lines += ["", f"Coupled ME against the monolithic reference of the cores (same method and "
                      f"tolerances): max ||o_ME - o_mono|| = {chk['max_diff_m']:.3g} m, bound "
                      f"{chk['bound_m']:g} m: **{chk['status']}**."]
        lines += [f"* {n}" for n in chk.get("substitutions", [])]
    if not report["table"]:
        return md_text(lines)
    n = len(report.get("vehicles", ("plant",)))
    over = f" (the largest of the {n} vehicles)" if n > 1 else ""
    lines += ["", f"Co-simulation deviation = max over a {report['grid_dt']:g} s grid of "
                  f"||o_A(cosim) - o_A({ref['label']})||{over}:", "",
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
    return md_text(lines)
