"""Command line: ``fltrack init | build | run | sweep | maps | convergence | verify | linearize |
formation | pack | container | refs | check | systems | docs | validate``."""
import argparse
import json
import os
import signal
import sys
from contextlib import contextmanager, nullcontext
from pathlib import Path

from .blocks import (FMU_DIR, FMU_SOURCE_DIR, RESULTS_DIR, ROOT, SCENARIO_DIR, SCENARIO_OUT,
                     built_by_fltrack, not_found)
from .master import ALGORITHMS, MasterError
from .ssp import SspError


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Each option's default in its help, where it has one and the help does not say it."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if (d is None or d is False or d == [] or d is argparse.SUPPRESS or "default" in text
                or not action.option_strings):
            return text
        return super()._get_help_string(action)


#: the files a run writes into its folder (fltrack.studies.run, .plots): what --force replaces
RUN_OUTPUTS = ("results.csv", "summary.json", "error.txt", "adaptive_steps.csv", "path3d.png",
               "path2d.png", "errors.png", "inputs.png", "formation_paths.png", "formation_errors.png",
               "formation_min_distance.png", "formation.gif")


def _fresh_folder(out, names, force):
    """fltrack.studies.output.fresh_folder: an earlier run's outputs refused unless force."""
    from .studies.output import fresh_folder
    fresh_folder(out, names, force)


def _fresh_file(path, force):
    if path.exists() and not force:
        raise MasterError(f"{path} exists: pass --force to replace it, or --out another file")
def _say(*args):
    """print, surviving a closed stdout (``fltrack run ... | head``): the rest of the output
    then goes nowhere and the run goes on."""
    try:
        print(*args)
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_gone()


def _stdout_gone():
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())   # also silences the flush at exit
    os.close(devnull)


def _progress(t, stop, wall):
    sys.stderr.write(f"\r  t = {t:8.3f} s of {stop:g} s ({100.0 * t / stop:5.1f} %), "
                     f"{wall:6.2f} s wall")
    if t >= stop:
        sys.stderr.write("\n")
    sys.stderr.flush()


def cmd_init(args):
    """Copy the scenarios (scenarios/: the TOMLs, their system files and parameter sets) to
    a folder to edit; their FMUs stay fltrack's (the system files' sources point at FMU_DIR
    by absolute path: the copies are run from anywhere, and the trust rule of
    fltrack.master.system admits that folder)."""
    dest = Path(args.dir)
    files = sorted(p for p in SCENARIO_DIR.rglob("*") if p.is_file() and p.suffix in
                   (".toml", ".ssd", ".ssv"))
    targets = [dest / p.relative_to(SCENARIO_DIR) for p in files]
    existing = [t for t in targets if t.exists()]
    if existing and not args.force:
        raise MasterError(f"{dest} already holds scenario files ({len(existing)}, e.g. "
                          f"{existing[0]}): pass --force to replace them, or init another folder")
    from .studies.output import write_text
    for src, target in zip(files, targets):
        target.parent.mkdir(parents=True, exist_ok=True)
        text = src.read_text()
        if src.suffix == ".ssd":    # ../../fmus/ is fltrack's FMU folder from scenarios/<system>/
            text = text.replace('source="../../fmus/', f'source="{FMU_DIR.as_posix()}/')
        write_text(target, text)
    _say(f"wrote {len(targets)} scenario files to {dest} (FMUs from {FMU_DIR}); run one with "
         f"fltrack run {dest / 'case_iii.toml'}")
    return 0


def cmd_build(args):
    """The FMI 2.0 CS FMUs (fmus/), their FMI 3.0 ME + CS variants (fmus/fmi3/), the
    independent C plant (fmus/c_plant.fmu, needs gcc) and the blocks compiled from their
    cores (fmus/compiled/ FMI 2.0 and fmus/compiled/fmi3/ FMI 3.0, the registry's compiled
    blocks; needs casadi and gcc)."""
    from .build.c_plant import CBuildError, build_c_plant
    from .build.fmi2 import build_all
    from .build.fmi3 import build_all3
    out = Path(args.out)
    for path in build_all(out):
        print(f"built {path}")
    if not args.fmi2_only:
        for path in build_all3(out / "fmi3"):
            print(f"built {path}")
        try:
            print(f"built {build_c_plant(out)}")
        except CBuildError as exc:  # the C plant is optional for everything but its tests
            print(f"skipped {out / 'c_plant.fmu'}: {exc}", file=sys.stderr)
        # the blocks compiled from their cores (needs casadi and gcc; docs/compiled.md)
        from .build.compiled import COMPILED_BLOCKS, build_compiled, build_compiled3
        for b in () if args.no_compiled else COMPILED_BLOCKS:
            for build, folder in ((build_compiled, out / "compiled"),
                                  (build_compiled3, out / "compiled" / "fmi3")):
                try:
                    print(f"built {build(b, folder)}")
                except CBuildError as exc:
                    print(f"skipped {folder / (b + '.fmu')}: {exc}", file=sys.stderr)
    return 0


def cmd_run(args):
    from .studies.run import run_scenario
    from .studies.scenario import load_scenario, parse_override, with_options
    scenario = load_scenario(args.scenario)
    overrides = dict(parse_override(s) for s in args.set)
    coupling = {k: v for k, v in (("feedthrough", args.feedthrough),
                                  ("loop_method", args.loop_method),
                                  ("loop_tolerance", args.loop_tolerance)) if v is not None}
    if args.no_feedthrough:
        coupling["no_feedthrough"] = (list(scenario.coupling.get("no_feedthrough", []))
                                      + args.no_feedthrough)
    coupling.update(_isolation_options(args))
    scenario = with_options(scenario, step=args.step, stop=args.stop_time,
                            algorithm=ALGORITHMS.get(args.algorithm, args.algorithm)
                            if args.algorithm else None, output_interval=args.output_interval,
                            overrides=overrides, adaptive=True if args.adaptive else None,
                            tolerance=args.tolerance, coupling=coupling,
                            allow_external=args.allow_external,
                            terminate="error" if args.terminate_is_error else None)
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
    suffix = "-me" if me else "-adaptive" if scenario.experiment.adaptive else ""
    out = Path(args.out or RESULTS_DIR / (scenario.name + suffix))
    _fresh_folder(out, RUN_OUTPUTS, args.force)
    _say(f"{scenario.name}: {scenario.description}")
    report = run_scenario(scenario, out, model_exchange=me,
                          me_options={"method": args.method, "rtol": args.rtol,
                                      "atol": args.atol, "max_step": args.max_step,
                                      "jacobian": args.jacobian},
                          instances=args.instances, plots=not args.no_plots,
                          gif=not args.no_gif, progress=None if args.quiet else _progress,
                          log=_say)
    result, info = report.result, report.summary
    if result.error is not None:
        print(f"error: {result.error}", file=sys.stderr)
        if result.rows:
            print(f"  results up to t = {result.time:g} s ({result.rows} rows) are in "
                  f"{out / 'results.csv'}", file=sys.stderr)
        else:
            print(f"  no results: the run stopped before its first row ({out / 'results.csv'} "
                  "holds the header only)", file=sys.stderr)
        print(f"  the error is in {out / 'error.txt'}, the run's settings in "
              f"{out / 'summary.json'}", file=sys.stderr)
        return getattr(result.error, "exit_code", 1)
    st = result.stats or {}
    if me and "nfev" in st:
        jac = (f", {st['njev']} Jacobians ({st['jacobian']}), {st['nlu']} LU decompositions"
               if st.get("jacobian") else "")
        _say(f"  solver: {st['method']}, {result.steps} steps, {st['nfev']} right-hand sides{jac}")
    for key in ("max_norm_y_last_10s", "peak_thrust", "peak_force", "peak_torque", "max_shape_error_last_10s",
                "max_agent_norm_y_last_10s", "min_distance", "min_distance_after_5s"):
        if info.get(key) is not None:
            _say(f"  {key} = {info[key]:.6g}")
    return 0


def cmd_sweep(args):
    from .studies.sweep import run_sweep
    info = run_sweep(args.sweepfile, args.out, scheduler=args.scheduler, workers=args.workers,
                     fmt=args.format, force=args.force)
    counts = ", ".join(f"{n} {s}" for s, n in info["counts"].items())
    _say(f"  wrote {Path(args.out) / 'runs.csv'} ({info['rows']} runs: {counts})"
         + (f" and {Path(args.out) / 'runs.parquet'}" if args.format == "parquet" else ""))
    from .studies.sweep import load_sweep
    from .studies.sweep.maps import MapError, write_maps
    try:   # the maps the swept axes allow (fltrack maps DIR redraws them)
        maps = write_maps(args.out, args.out, spec=load_sweep(args.sweepfile))
    except MapError as exc:
        print(f"warning: no maps drawn: {exc}", file=sys.stderr)
        return 0
    if maps:
        _say(f"  maps: {', '.join(p.name for p in maps)}")
    return 0


def cmd_convergence(args):
    from .studies.convergence import DEFAULT_STEPS, study
    from .studies.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    steps = tuple(args.steps) if args.steps else DEFAULT_STEPS
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}-convergence")
    _fresh_folder(out, ("convergence.json", "convergence.md", "convergence.png"), args.force)
    with _study_folder(out):
        report = study(scenario, steps, instances=args.instances, bisect=not args.no_bisect,
                       reference=args.reference, levels=args.richardson_levels,
                       h0=args.richardson_h0, progress=_say)
        return _convergence_files(scenario, report, out)


def _convergence_files(scenario, report, out):
    from .studies.convergence import markdown, reference_label
    from .studies.plots import plot_convergence
    (out / "convergence.json").write_text(json.dumps(report, indent=2) + "\n")
    md = markdown(report)
    (out / "convergence.md").write_text(md)
    wrote = ["convergence.json"]
    if report["table"]:
        plot_convergence(report["table"], out / "convergence.png",
                         f"{scenario.name}: deviation vs h", fits=report["fits"],
                         reference=reference_label(report))
        wrote.append("convergence.png")
    _say(md)
    _say(f"wrote {out / 'convergence.md'}, {', '.join(wrote)}")
    return 0 if report["reference"].get("status", "ok") == "ok" else 1


@contextmanager
def _study_folder(out):
    """A study's output folder, locked; an interruption (or another error stopping the
    study) leaves its message in error.txt there."""
    from .studies.output import locked, write_text
    with locked(out, _say):
        (out / "error.txt").unlink(missing_ok=True)
        try:
            yield
        except MasterError as exc:
            write_text(out / "error.txt", f"{exc}\n", lambda line: print(line, file=sys.stderr))
            raise


def cmd_verify(args):
    """Co-simulation against coupled model exchange or, where some component has no ME, the
    Richardson extrapolation of the co-simulation (fltrack.studies.verify)."""
    from .studies.scenario import load_scenario, with_options
    from .studies.verify import VERIFY_STEPS, verify
    scenario = with_options(load_scenario(args.scenario), stop=args.stop_time,
                            coupling=_isolation_options(args), allow_external=args.allow_external)
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}-verify")
    steps = tuple(args.steps) if args.steps else VERIFY_STEPS
    _fresh_folder(out, ("verify.json", "verify.md", "verify.png", "model_exchange.csv"),
                  args.force)
    with _study_folder(out):
        report = verify(scenario, steps, method=args.method, rtol=args.rtol, atol=args.atol,
                        jacobian=args.jacobian, out_dir=out, reference=args.reference,
                        levels=args.richardson_levels, h0=args.richardson_h0, progress=_say)
        return _verify_files(scenario, report, out)


def _verify_files(scenario, report, out):
    from .studies.plots import plot_convergence
    from .studies.verify import markdown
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
    _say(md)
    _say(f"wrote {out / 'verify.md'}, {', '.join(wrote)}")
    return 0 if report["ok"] else 1


def cmd_linearize(args):
    """The closed loop linearized around its tracking solution at --at (tangent space of
    SO(3) for rotations), its eigenvalues by block, against the pole placement
    (fltrack.studies.linearize)."""
    import math
    from .studies.linearize import linearize, report_lines, write
    from .studies.scenario import load_scenario, parse_override, with_options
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
    from .studies.sweep.maps import MapError, recorded_spec, write_maps
    src = Path(args.dir)
    out = Path(args.out) if args.out else (src if src.is_dir() else src.parent)
    try:
        paths = write_maps(src, out, spec=recorded_spec(src if src.is_dir() else src.parent))
    except MapError as exc:
        raise MasterError(str(exc)) from None
    if not paths:
        _say(f"{src}: the table has no run yet: no map written")
    for path in paths:
        _say(f"  wrote {path}")
    return 0


def cmd_pack(args):
    """A self-contained .ssp of a scenario: FMUs inside, all parameter values inline."""
    from .master.optional import effective_for_packing
    from .ssp import packed, ssd_bytes, write_ssp
    from .studies.scenario import load_scenario, with_options
    scenario = with_options(load_scenario(args.scenario), allow_external=args.allow_external)
    ex = scenario.experiment
    sysdef = scenario.system_def()
    for comp in sysdef.components:
        if not comp.path.is_file():
            where = f"{comp.origin}: " if comp.origin else ""
            raise MasterError(f"{where}component '{comp.name}': "
                              + not_found(comp.path, "component source"))
    sysdef, notes = effective_for_packing(sysdef, scenario.parameter_sets(), scenario.record)
    for note in notes:
        _say(f"  {note}")
    system, resources = packed(sysdef, (), ex.start, ex.stop)
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}.ssp")
    _fresh_file(out, args.force)
    write_ssp(out, ssd_bytes(system, step=ex.step), resources)
    print(f"wrote {out}")
    return 0


def cmd_container(args):
    """The whole loop of a scenario as one FMI 2 CS FMU (fmpy's container binary)."""
    from .studies.scenario import load_scenario, with_options
    from .toolchains.container import build_container
    scenario = with_options(load_scenario(args.scenario), step=args.step)
    ex = scenario.experiment
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}_container.fmu")
    _fresh_file(out, args.force)
    build_container(scenario.system_def(), scenario.parameter_sets(), ex.step, out,
                    record=scenario.record, start=ex.start, stop=ex.stop)
    print(f"wrote {out} (Jacobi, h = {ex.step:g} s; run it with fmpy.simulate_fmu)")
    return 0


def cmd_refs(args):
    """Regenerate the cross-check folders (crosscheck/<model>/) from the built FMUs."""
    from .blocks import BLOCKS
    from .build.ref_results import write_crosscheck
    for block in BLOCKS:
        fmu = Path(args.fmus) / block.fmu_file
        if not fmu.is_file():
            hint = ("" if built_by_fltrack(fmu) else
                    f" (the references come from fltrack's own FMUs: 'fltrack build --out {args.fmus}')")
            raise MasterError(not_found(fmu, f"FMU of block '{block.name}'") + hint)
        print(f"wrote {write_crosscheck(block.name, fmu, args.out)}")
    return 0


def cmd_systems(args):
    from .ssp.quadrotor import write_quadrotor_c
    from .ssp.vehicles import write_vehicles
    out = Path(args.out)
    for p in write_vehicles(out) + write_quadrotor_c(out / "quadrotor_c", scenario_dir=out):
        print(f"wrote {p}")
    return 0


def cmd_formation(args):
    from .ssp.formation import make_formation, write_formation
    names = [n.strip() for n in args.names.split(",")] if args.names else None
    f = make_formation(args.n, args.radius, args.graph, names, args.edges, args.kappa,
                       phase_error=args.phase_error, vehicle=args.vehicle)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    same = []
    for p in write_formation(args.out, f, fmu_dir=FMU_SOURCE_DIR, scenario_dir=args.scenarios,
                             prefix=args.prefix, cases=cases, force=args.force, unchanged=same):
        print(f"{'unchanged' if p in same else 'wrote'} {p}")
    return 0


def cmd_docs(args):
    from .build.docs import write_interface_docs, write_wiring_docs
    print(f"wrote {write_interface_docs(Path(args.out))}")
    print(f"wrote {write_wiring_docs(Path(args.wiring))}")
    return 0


def _fmus_in(target, command):
    """The .fmu files a check/validate command works on (a folder searched recursively, or
    one file), or an error message."""
    target = Path(target)
    if not target.exists():
        return None, f"{command}: {not_found(target)}"
    if target.is_file():
        return [target], None
    fmus = sorted(target.rglob("*.fmu"))
    if not fmus:
        hint = ": run 'fltrack build' first" if built_by_fltrack(target) else ""
        return None, f"{command}: no .fmu files in {target}{hint}"
    return fmus, None


def cmd_check(args):
    """Every compliance gate (fmpy validate, fmutool -check, the audit, the masters' rules,
    the live probe) on each FMU, every finding graded error or warning
    (fltrack.toolchains.compliance).  Exit status 1 if any FMU has an error."""
    from .toolchains.compliance import errors, findings, report
    fmus, problem = _fmus_in(args.dir, "check")
    if problem:
        print(problem, file=sys.stderr)
        return 1
    bad = 0
    for f in fmus:
        found = findings(f)
        print("\n".join(report(f, found)))
        bad += bool(errors(found))
    if len(fmus) > 1:
        print(f"{len(fmus)} FMUs, {bad} with errors")
    return 1 if bad else 0


def cmd_validate(args):
    from fmpy.validation import validate_fmu
    fmus, problem = _fmus_in(args.dir, "validate")
    if problem:
        print(problem, file=sys.stderr)
        return 1
    bad = 0
    for f in fmus:
        problems = validate_fmu(str(f))
        print(f"{f}: " + ("ok" if not problems else f"{len(problems)} problem(s)"))
        for p in problems:
            print(f"  {p}")
        bad += bool(problems)
    return 1 if bad else 0


def _isolation_options(args):
    """The [coupling] entries of --isolate and --call-timeout."""
    out = {"isolate": True} if args.isolate else {}
    if args.call_timeout is not None:
        out["call_timeout"] = args.call_timeout
    return out


def _trust_options(p, isolation=True):
    p.add_argument("--allow-external", action="store_true",
                   help="load component sources from outside the system file's folder (and "
                        "fltrack's fmus/); for a packed .ssp, from outside the archive")
    if isolation:
        p.add_argument("--isolate", action="store_true",
                       help="co-simulation: each FMU in a worker process of its own (a crash or "
                            "hang of an FMU becomes an error naming it; costs time per step)")
        p.add_argument("--call-timeout", type=float, metavar="SECONDS",
                       help="--isolate: how long an FMU may take to answer before it counts as "
                            "hung (default 60 s)")


def _richardson_options(p):
    p.add_argument("--richardson-h0", type=float,
                   help="Richardson reference: first step [s] of the halving (default: the "
                        "scenario's step)")
    p.add_argument("--richardson-levels", type=int, default=4,
                   help="Richardson reference: stable runs h0, h0/2, ... (default 4: three "
                        "fit the order, the fourth checks the asymptotic range)")


def _jacobian_option(p, prefix="", default=None):
    from .master.jacobian import JACOBIANS
    p.add_argument("--jacobian", choices=JACOBIANS, default=default,
                   help=prefix + "where the solver's Jacobian comes from: fmu (the FMUs' "
                        "directional derivatives through the connections, differences of a "
                        "component that provides none), component-fd (every component by its "
                        "own differences), fd (scipy's finite differences of the whole "
                        "right-hand side); auto (default) is fmu for Radau, BDF and LSODA")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="fltrack", description=__doc__.replace("``", ""),
                                     formatter_class=_HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    force = {"action": "store_true",
             "help": "replace the outputs of an earlier run (without it an existing output "
                     "is an error)"}
    real_sub_add = sub.add_parser

    def add_parser(name, **kw):   # every subcommand: defaults in the help, its docstring
        return real_sub_add(name, formatter_class=_HelpFormatter,
                            description=kw.get("description", kw.get("help")), **kw)
    sub.add_parser = add_parser

    p = sub.add_parser("build", help="build the FMUs into fltrack's FMU folder (fmus/ of a "
                                     "clone; $FLTRACK_HOME/fmus, default "
                                     "~/.local/share/fltrack/fmus, when installed)")
    p.add_argument("--out", default=str(FMU_DIR),
                   help="folder for the FMUs (FMI 3.0 variants in <out>/fmi3/, compiled "
                        "blocks in <out>/compiled/); the scenarios look in the default one")
    p.add_argument("--fmi2-only", action="store_true",
                   help="only the FMI 2.0 FMUs (no FMI 3.0 variants, no C plant, no compiled "
                        "blocks): all that fltrack run needs for the paper's cases")
    p.add_argument("--no-compiled", action="store_true",
                   help="no compiled blocks (fmus/compiled/, minutes of gcc for the "
                        "exosystem): the FMI 2.0 and 3.0 FMUs and the C plant, all that "
                        "fltrack verify needs")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("init", help="copy the scenarios into a folder to edit (run them "
                                    "with fltrack run DIR/case_iii.toml)")
    p.add_argument("dir", help="the folder to write the scenarios into (created if missing)")
    p.add_argument("--force", action="store_true",
                   help="replace scenario files already in the folder (without it they are "
                        "an error)")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("run", help="run a scenario through the FMUs; writes results.csv and plots")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--step", type=float, help="communication step h [s] (default: the "
                                              "scenario's)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the scenario's)")
    p.add_argument("--output-interval", type=float,
                   help="time between recorded rows [s] (default: the scenario's)")
    p.add_argument("--adaptive", action="store_true",
                   help="adaptive communication step (step doubling, rollback via FMU state); "
                        "--step is then the first step")
    p.add_argument("--tolerance", type=float,
                   help="adaptive step: local error tolerance (default: the scenario's, 1e-3 "
                        "if it gives none)")
    p.add_argument("--algorithm", choices=sorted(ALGORITHMS),
                   help="gs (Gauss-Seidel) or jacobi (default: the scenario's)")
    p.add_argument("--out", help="output folder (default results/<scenario>, "
                                 "results/<scenario>-adaptive with --adaptive, "
                                 "results/<scenario>-me with --model-exchange)")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--instances", choices=("fmu", "core"), default="fmu",
                   help="fmu: through the FMUs (default); core: the model cores in-process")
    p.add_argument("--model-exchange", action="store_true",
                   help="integrate the ME FMUs together with one scipy solver (coupled model "
                        "exchange; CS-only components replaced by fmus/fmi3/ variants); "
                        "default output folder results/<scenario>-me")
    p.add_argument("--method", help="--model-exchange: scipy solver, DOP853 (default), Radau, "
                                    "RK45, BDF or LSODA")
    p.add_argument("--rtol", type=float, help="--model-exchange: relative tolerance (default 1e-10)")
    p.add_argument("--atol", type=float, help="--model-exchange: absolute tolerance (default 1e-10)")
    p.add_argument("--max-step", type=float,
                   help="--model-exchange: largest solver step [s] (default: unbounded)")
    _jacobian_option(p, "--model-exchange, implicit methods: ")
    p.add_argument("--feedthrough", choices=("declared", "measured"),
                   help="where the master takes the outputs' direct dependencies on inputs "
                        "from: the model descriptions (declared, default) or a measurement at "
                        "initialization (measured)")
    p.add_argument("--no-feedthrough", action="append", default=[], metavar="COMPONENT.OUTPUT",
                   help="declare outputs free of direct feedthrough (fnmatch pattern, e.g. "
                        "'plant.*'; repeatable): for FMUs that cannot declare dependencies")
    p.add_argument("--loop-method", choices=("auto", "fixed-point", "newton"),
                   help="how algebraic loops are solved (default auto)")
    p.add_argument("--loop-tolerance", type=float,
                   help="algebraic loops: convergence tolerance (default 1e-10)")
    p.add_argument("--terminate-is-error", action="store_true",
                   help="an FMU's request to end the simulation is an error (status error, "
                        "exit 1); default: the run ends there normally (status terminated, "
                        "exit 0; the scenario's [experiment] terminate = \"error\" does the same)")
    p.add_argument("--no-plots", action="store_true",
                   help="write results.csv and summary.json only (no PNG, no GIF)")
    p.add_argument("--no-gif", action="store_true", help="formations: skip the animation")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    _trust_options(p)
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="run a sweep file (grids and Monte-Carlo samples of a "
                                     "scenario's parameters) on Dask; writes runs.csv, resumes")
    p.add_argument("sweepfile", help="the sweep file (.toml; docs/robustness.md, 'Sweep files')")
    p.add_argument("--out", required=True,
                   help="output folder: runs.csv, sweep.json (runs.parquet); the same command "
                        "on it again resumes")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786) instead of a "
                        "LocalCluster on this machine")
    p.add_argument("--workers", type=int,
                   help="LocalCluster: number of process workers (default: the CPU count)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="parquet: also runs.parquet (pyarrow), written at the end and on any "
                        "stop")
    p.add_argument("--force", action="store_true",
                   help="replace the results of another sweep in --out (without it they are "
                        "an error; the same sweep resumes)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("formation", help="generate the SSP system of an N-agent formation")
    p.add_argument("--n", type=int, default=7, help="number of agents (the first is the leader)")
    p.add_argument("--radius", type=float, default=10.0, help="polygon radius [m]")
    p.add_argument("--graph", default="wheel", help="wheel, ring, line, star or complete")
    p.add_argument("--edges", help="explicit graph: 'a0>a1,a1-a2' (> one way, - both ways)")
    p.add_argument("--names", help="comma-separated agent names (default a0..a<n-1>)")
    p.add_argument("--kappa", type=float, default=5.0, help="consensus gain [1/s]")
    p.add_argument("--vehicle", default="quadrotor",
                   help="the agents' vehicle class (fltrack/ssp/vehicles.py: quadrotor, ...)")
    p.add_argument("--phase-error", type=float, default=0.0,
                   help="followers' first estimate of the reference: the plan, this many rad late")
    p.add_argument("--out", default=str(SCENARIO_OUT / "formation"),
                   help="folder for the system file (SystemStructure.ssd) and the cases' .ssv")
    p.add_argument("--scenarios", default=str(SCENARIO_OUT),
                   help="where to write the nominal/disturbed/mismatch scenario files")
    p.add_argument("--prefix", default="formation", help="scenario file name prefix")
    p.add_argument("--cases", default="nominal,disturbed,mismatch",
                   help="which of nominal, disturbed, mismatch to write")
    p.add_argument("--force", action="store_true",
                   help="overwrite existing files with other content (by default the "
                        "committed formation in scenarios/ is never changed)")
    p.set_defaults(func=cmd_formation)

    p = sub.add_parser("convergence", help="co-simulation deviation from the monolithic reference vs h")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--steps", type=float, nargs="+",
                   help="communication steps [s] (default: DEFAULT_STEPS of "
                        "fltrack/studies/convergence.py, 1 ms to 0.1 s)")
    p.add_argument("--out", help="output folder (default results/<scenario>-convergence)")
    p.add_argument("--instances", choices=("fmu", "core"), default="fmu",
                   help="fmu: the co-simulation through the FMUs; core: the model cores "
                        "in-process")
    p.add_argument("--no-bisect", action="store_true", help="skip the search for the largest stable h")
    p.add_argument("--force", **force)
    p.add_argument("--reference", choices=("auto", "monolithic", "richardson"), default="auto",
                   help="auto (default): the monolithic solution of the cores where every "
                        "component has one, else the Richardson extrapolation of the "
                        "co-simulation under step halving")
    _richardson_options(p)
    p.set_defaults(func=cmd_convergence)

    p = sub.add_parser("verify", help="co-simulation against coupled model exchange (FMI 3 ME FMUs) "
                                      "or a Richardson reference")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--steps", type=float, nargs="+",
                   help="communication steps [s] (default: VERIFY_STEPS of "
                        "fltrack/studies/verify.py, 1 ms to 20 ms)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the scenario's)")
    p.add_argument("--force", **force)
    p.add_argument("--method", default="DOP853", help="scipy solver: DOP853 (default), Radau, ...")
    p.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance")
    p.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance")
    _jacobian_option(p, "coupled ME, implicit methods: ", "auto")
    p.add_argument("--out", help="output folder (default results/<scenario>-verify)")
    p.add_argument("--reference", choices=("auto", "me", "richardson"), default="auto",
                   help="auto (default): coupled model exchange where every component has ME "
                        "(or an fltrack FMI 3 twin), else the Richardson extrapolation of the "
                        "co-simulation under step halving; richardson forces the latter (and "
                        "compares it with coupled ME where that can be built)")
    _richardson_options(p)
    _trust_options(p)
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("linearize", help="the closed loop linearized around its tracking "
                                         "solution at a time: A, eigenvalues, pole placement")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_i_hover) or a .toml path")
    p.add_argument("--at", type=float, required=True, help="time T [s] of the linearization")
    p.add_argument("--jacobian", choices=("fmu", "component-fd"), default="fmu",
                   help="fmu (default): the FMUs' directional derivatives where provided, "
                        "central differences of a component elsewhere; component-fd: every "
                        "component by central differences")
    p.add_argument("--rtol", type=float, default=1e-10, help="the run to T: relative tolerance")
    p.add_argument("--atol", type=float, default=1e-10, help="the run to T: absolute tolerance")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--embedded", action="store_true",
                   help="keep the nine entries of each rotation matrix (no tangent space)")
    p.add_argument("--full", action="store_true", help="print all of A (default: the vehicle loop)")
    p.add_argument("--out", help="write A (and more) to a .npz or a .csv file")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("maps", help="redraw a sweep's maps (bound against p and mass ratio, "
                                    "divergence boundaries, region of attraction) from its "
                                    "result table")
    p.add_argument("dir", help="the sweep's folder (its runs.csv, else runs.parquet) or a "
                               "result table file")
    p.add_argument("--out", help="the folder for the PNGs and maps.json (default: the table's "
                                 "folder)")
    p.set_defaults(func=cmd_maps)

    p = sub.add_parser("pack", help="write a scenario as a self-contained .ssp (FMUs inside)")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--out", help="the .ssp file (default results/<scenario>.ssp)")
    _trust_options(p, isolation=False)
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_pack)

    from .studies.swap import add_command as add_swap
    add_swap(sub, force)

    p = sub.add_parser("container", help="write a scenario's whole loop as one container FMU")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--step", type=float,
                   help="communication step of the container [s] (default: the scenario's)")
    p.add_argument("--out", help="the .fmu file (default results/<scenario>_container.fmu)")
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_container)

    p = sub.add_parser("refs", help="regenerate the cross-check reference folders")
    p.add_argument("--fmus", default=str(FMU_DIR), help="folder of the built FMUs")
    p.add_argument("--out", default=str(ROOT / "crosscheck"),
                   help="the cross-check folder to (re)write (<out>/<model name>/)")
    p.set_defaults(func=cmd_refs)

    p = sub.add_parser("systems", help="regenerate the SSP system files of every vehicle (fltrack/ssp/vehicles.py)")
    p.add_argument("--out", default=str(SCENARIO_DIR),
                   help="the scenarios folder (writes <vehicle>/ for every vehicle, its FMU sets' folders "
                        "(quadrotor_compiled/), quadrotor_c/, the sets' and the C-plant TOMLs)")
    p.set_defaults(func=cmd_systems)

    p = sub.add_parser("docs", help="regenerate docs/interfaces.md (from the interface tables) "
                                    "and docs/wiring.md (from the SSP files and scenarios)")
    p.add_argument("--out", default=str(ROOT / "docs" / "interfaces.md"),
                   help="the interface document to (re)write")
    p.add_argument("--wiring", default=str(ROOT / "docs" / "wiring.md"),
                   help="the wiring document to (re)write")
    p.set_defaults(func=cmd_docs)

    p = sub.add_parser("check", help="compliance gates for every FMU in a folder (or one FMU), "
                                     "findings graded error / warning; exit status 1 on errors")
    p.add_argument("dir", nargs="?", default=str(FMU_DIR),
                   help="a folder (searched recursively) or one .fmu (default: fmus/)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("validate", help="fmpy validate every FMU in a folder (or one FMU)")
    p.add_argument("dir", nargs="?", default=str(FMU_DIR),
                   help="a folder (searched recursively) or one .fmu (default: fmus/)")
    p.set_defaults(func=cmd_validate)

    args = parser.parse_args(argv)
    from .master.interrupts import Interrupted, deferred, pending
    # the commands that run simulations defer SIGINT/SIGTERM to their next communication
    # point (fltrack.master.interrupts); the others keep Python's default
    simulating = args.command in ("run", "sweep", "verify", "convergence")
    scope = deferred() if simulating else nullcontext()
    try:
        with scope:
            rc = args.func(args)
            # after the last simulation (a signal left from an earlier deferred scope in this
            # process, e.g. a test's, is no interruption of a command that defers none)
            if simulating and pending() is not None and rc != 128 + pending():
                print(f"interrupted ({signal.Signals(pending()).name})", file=sys.stderr)
                return 128 + pending()
            return rc
    except Interrupted as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except (MasterError, SspError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)
    except BrokenPipeError:
        _stdout_gone()
        return 1
    except OSError as exc:   # a file that cannot be written outside the run's own guards
        name = f" {exc.filename}" if exc.filename else ""
        print(f"error: cannot write{name}: {exc.strerror or exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
