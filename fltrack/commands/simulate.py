"""The commands that simulate or study a scenario: ``fltrack run | sweep | convergence |
verify | linearize | maps``."""
import json
import sys
from pathlib import Path

from ..master import ALGORITHMS, MasterError
from .common import (RUN_OUTPUTS, default_folder, fresh_folder, isolation_options,
                     output_folder, progress,
                     say, study_folder, warn)


def cmd_run(args):
    from ..studies.run import run_scenario
    from ..studies.scenario import load_scenario, parse_override, with_options
    scenario = load_scenario(args.scenario)
    overrides = dict(parse_override(s) for s in args.set)
    coupling = {k: v for k, v in (("feedthrough", args.feedthrough),
                                  ("loop_method", args.loop_method),
                                  ("loop_tolerance", args.loop_tolerance)) if v is not None}
    if args.no_feedthrough:
        coupling["no_feedthrough"] = (list(scenario.coupling.get("no_feedthrough", []))
                                      + args.no_feedthrough)
    coupling.update(isolation_options(args))
    scenario = with_options(scenario, step=args.step, stop=args.stop_time,
                            algorithm=ALGORITHMS.get(args.algorithm, args.algorithm)
                            if args.algorithm else None, output_interval=args.output_interval,
                            overrides=overrides, adaptive=True if args.adaptive else None,
                            tolerance=args.tolerance, coupling=coupling,
                            allow_external=args.allow_external,
                            terminate="error" if args.terminate_is_error else None,
                            max_values=args.max_values)
    me = args.model_exchange
    if me:
        given = [f for f, v in (("--step", args.step), ("--algorithm", args.algorithm),
                                ("--adaptive", args.adaptive), ("--tolerance", args.tolerance),
                                ("--instances core", args.instances == "core"),
                                ("--feedthrough", args.feedthrough),
                                ("--isolate", args.isolate),
                                ("--call-timeout", args.call_timeout)) if v]
        if given:
            raise MasterError(f"{', '.join(given)}: not used by --model-exchange, which "
                              "integrates the ME FMUs with one solver (its options: --method, "
                              "--rtol, --atol, --max-step)")
    elif (args.method, args.rtol, args.atol, args.max_step, args.jacobian) != (None,) * 5:
        raise MasterError("--method, --rtol, --atol, --max-step and --jacobian apply to "
                          "--model-exchange only")
    kind = "me" if me else "adaptive" if scenario.experiment.adaptive else ""
    out = output_folder(args.out, default_folder(scenario.name, kind, args, RUN_NAMING))
    # an earlier run's outputs are replaced only once this run has passed every check and
    # written its first row (fltrack.studies.run: replace)
    fresh_folder(out, RUN_OUTPUTS, args.force, remove=False)
    say(f"{scenario.name}: {scenario.description}")
    report = run_scenario(scenario, out, model_exchange=me,
                          me_options={"method": args.method, "rtol": args.rtol,
                                      "atol": args.atol, "max_step": args.max_step,
                                      "jacobian": args.jacobian},
                          instances=args.instances, plots=not args.no_plots,
                          gif=not args.no_gif, progress=None if args.quiet else progress(),
                          log=say, replace=RUN_OUTPUTS)
    result, info = report.result, report.summary
    if result.error is not None:
        warn(f"error: {result.error}")
        if result.rows:
            warn(f"  results up to t = {result.time:g} s ({result.rows} rows) are in "
                 f"{out / 'results.csv'}")
        elif report.restored:
            warn(f"  no results: the run stopped before its first row; the earlier results "
                 f"in {out} are kept")
            return getattr(result.error, "exit_code", 1)
        else:
            warn(f"  no results: the run stopped before its first row ({out / 'results.csv'} "
                 "holds the header only)")
        warn(f"  the error is in {out / 'error.txt'}, the run's settings in "
              f"{out / 'summary.json'}")
        return getattr(result.error, "exit_code", 1)
    st = result.stats or {}
    if me and "nfev" in st:
        jac = (f", {st['njev']} Jacobians ({st['jacobian']}), {st['nlu']} LU decompositions"
               if st.get("jacobian") else "")
        say(f"  solver: {st['method']}, {result.steps} steps, {st['nfev']} right-hand sides{jac}")
    for key in ("max_norm_y_last_10s", "peak_thrust", "peak_force", "peak_torque", "max_shape_error_last_10s",
                "max_agent_norm_y_last_10s", "min_distance", "min_distance_after_5s"):
        if info.get(key) is not None:
            say(f"  {key} = {info[key]:.6g}")
    return 0


#: the options of fltrack run that name its default folder (their defaults: no part);
#: --adaptive is the kind, the trust and isolation options change no result
RUN_NAMING = {"step": None, "stop_time": None, "output_interval": None, "algorithm": None,
              "set": [], "tolerance": None, "instances": "fmu", "method": None, "rtol": None,
              "atol": None, "max_step": None, "jacobian": None, "feedthrough": None,
              "no_feedthrough": [], "terminate_is_error": False}


#: the same for fltrack verify
VERIFY_NAMING = {"reference": "auto", "stop_time": None, "steps": None, "method": "DOP853",
                 "rtol": 1e-10, "atol": 1e-10, "jacobian": "auto", "richardson_h0": None,
                 "richardson_levels": 4}


def cmd_sweep(args):
    from ..studies.sweep import run_sweep
    output_folder(args.out, None)   # not empty, not a file
    from ..toolchains.sweep_native import native_row   # C FMUs alone: runs in a native loop
    info = run_sweep(args.sweepfile, args.out, scheduler=args.scheduler, workers=args.workers,
                     fmt=args.format, force=args.force, native=native_row)
    counts = ", ".join(f"{n} {s}" for s, n in info["counts"].items())
    say(f"  wrote {Path(args.out) / 'runs.csv'} ({info['rows']} runs: {counts})"
         + (f" and {Path(args.out) / 'runs.parquet'}" if args.format == "parquet" else ""))
    from ..studies.sweep import load_sweep
    from ..studies.sweep.maps import MapError, write_maps
    try:   # the maps the swept axes allow (fltrack maps DIR redraws them)
        maps = write_maps(args.out, args.out, spec=load_sweep(args.sweepfile))
    except MapError as exc:
        print(f"warning: no maps drawn: {exc}", file=sys.stderr)
        return 0
    if maps:
        say(f"  maps: {', '.join(p.name for p in maps)}")
    return 0


def cmd_convergence(args):
    from ..studies.convergence import DEFAULT_STEPS, study
    from ..studies.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    steps = _study_steps(args.steps, DEFAULT_STEPS)
    out = output_folder(args.out, default_folder(
        scenario.name, "convergence", args, {"steps": None, "instances": "fmu",
                                             "reference": "auto", "no_bisect": False}))
    _check_study(scenario, out, args.instances)
    fresh_folder(out, ("convergence.json", "convergence.md", "convergence.png"), args.force)
    with study_folder(out):
        report = study(scenario, steps, instances=args.instances, bisect=not args.no_bisect,
                       reference=args.reference, levels=args.richardson_levels,
                       h0=args.richardson_h0, progress=say)
        return _convergence_files(scenario, report, out)


def _study_steps(given, default):
    """--steps of a study (default: default), each a finite step > 0 s (MasterError)."""
    import math
    steps = tuple(given) if given else default
    for h in steps:
        if not (math.isfinite(h) and h > 0):
            raise MasterError(f"--steps: {h!r} is not a communication step > 0 s")
    return steps


def _check_study(scenario, out, instances="fmu"):
    """A study's checks before its folder is touched (an earlier study's outputs removed
    with --force, error.txt written): the folder not in use, the scenario's experiment,
    and its system, parameters and options as the co-simulation master builds them."""
    import math
    from ..master.typed_io import REAL_MAX, shown
    from ..studies.output import refuse_if_in_use
    from ..studies.run import prepare
    refuse_if_in_use(out)
    ex = scenario.experiment   # (its step and grid are the study's own)
    for name in ("start", "stop"):
        v = getattr(ex, name)
        if not (isinstance(v, (int, float)) and abs(v) <= REAL_MAX and math.isfinite(v)):
            raise MasterError(f"experiment: {name} = {shown(v)} is not a finite number")
    if not ex.stop > ex.start:
        raise MasterError(f"experiment: stop time {ex.stop!r} must be after start time "
                          f"{ex.start!r}")
    if instances == "fmu":
        prepare(scenario)
    else:   # as fltrack.studies.convergence.run_cosim builds the in-process cores
        from ..master import CoSimulation
        CoSimulation(scenario.system, scenario.parameter_sets(), [], instances=instances)


def _convergence_files(scenario, report, out):
    from ..studies.convergence import markdown, reference_label
    from ..studies.plots import plot_convergence
    (out / "convergence.json").write_text(json.dumps(report, indent=2) + "\n")
    md = markdown(report)
    (out / "convergence.md").write_text(md)
    wrote = ["convergence.json"]
    if report["table"]:
        plot_convergence(report["table"], out / "convergence.png",
                         f"{scenario.name}: deviation vs h", fits=report["fits"],
                         reference=reference_label(report))
        wrote.append("convergence.png")
    say(md)
    say(f"wrote {out / 'convergence.md'}, {', '.join(wrote)}")
    return 0 if report["reference"].get("status", "ok") == "ok" else 1


def cmd_verify(args):
    """Co-simulation against coupled model exchange or, where some component has no ME, the
    Richardson extrapolation of the co-simulation (fltrack.studies.verify)."""
    from ..studies.scenario import load_scenario, with_options
    from ..studies.verify import VERIFY_STEPS, verify
    scenario = with_options(load_scenario(args.scenario), stop=args.stop_time,
                            coupling=isolation_options(args), allow_external=args.allow_external)
    out = output_folder(args.out, default_folder(scenario.name, "verify", args, VERIFY_NAMING))
    steps = _study_steps(args.steps, VERIFY_STEPS)
    _check_study(scenario, out)
    fresh_folder(out, ("verify.json", "verify.md", "verify.png", "model_exchange.csv"),
                  args.force)
    with study_folder(out):
        report = verify(scenario, steps, method=args.method, rtol=args.rtol, atol=args.atol,
                        jacobian=args.jacobian, out_dir=out, reference=args.reference,
                        levels=args.richardson_levels, h0=args.richardson_h0, progress=say)
        return _verify_files(scenario, report, out)


def _verify_files(scenario, report, out):
    from ..studies.plots import plot_convergence
    from ..studies.verify import markdown
    (out / "verify.json").write_text(json.dumps(report, indent=2) + "\n")
    md = markdown(report)
    (out / "verify.md").write_text(md)
    wrote = ["verify.json"]
    ref = report["reference"]
    if report["table"]:
        what = ("coupled model exchange" if ref["kind"] == "model_exchange"
                else "Richardson extrapolation")
        plot_convergence(report["table"], out / "verify.png",
                         f"{scenario.name}: co-simulation vs {what}",
                         fits=report["fits"], reference=ref["label"])
        wrote.append("verify.png")
    if report["model_exchange"] is not None:
        wrote.append("model_exchange.csv")
    say(md)
    say(f"wrote {out / 'verify.md'}, {', '.join(wrote)}")
    return 0 if report["ok"] else 1


def cmd_linearize(args):
    """The closed loop linearized around its tracking solution at --at (tangent space of
    SO(3) for rotations), its eigenvalues by block, against the pole placement
    (fltrack.studies.linearize)."""
    import math
    from ..studies.linearize import linearize, report_lines, write
    from ..studies.scenario import load_scenario, parse_override, with_options
    overrides = dict(parse_override(s) for s in args.set)
    scenario = with_options(load_scenario(args.scenario), overrides=overrides)
    if not math.isfinite(args.at):
        raise MasterError(f"--at {args.at!r}: not a finite time")
    notes = []
    lin = linearize(scenario, args.at, jacobian=args.jacobian, rtol=args.rtol, atol=args.atol,
                    tangent=not args.embedded, notes=notes)
    for n in notes:
        print(f"  {n}")
    print("\n".join(report_lines(lin, full_matrix=args.full)))
    if args.out:
        print(f"wrote {write(lin, args.out)}")
    return 0


def cmd_maps(args):
    from ..studies.sweep.maps import MapError, recorded_spec, write_maps
    src = Path(args.dir)
    out = Path(args.out) if args.out else (src if src.is_dir() else src.parent)
    try:
        paths = write_maps(src, out, spec=recorded_spec(src if src.is_dir() else src.parent))
    except MapError as exc:
        raise MasterError(str(exc)) from None
    if not paths:
        say(f"{src}: the table has no run yet: no map written")
    for path in paths:
        say(f"  wrote {path}")
    return 0
