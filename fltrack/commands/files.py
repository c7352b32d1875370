"""The commands that write or check files: ``fltrack init | build | pack | container | refs |
systems | formation | docs | check | validate``."""
import sys
from pathlib import Path

from ..blocks import (FMU_DIR, FMU_SOURCE_DIR, RESULTS_DIR, SCENARIO_DIR, built_by_fltrack,
                      not_a_file, not_found)
from ..master import MasterError
from .common import fmus_in, fresh_file, say


def cmd_init(args):
    """Copy the scenarios (scenarios/: the TOMLs, their system files and parameter sets) to
    a folder to edit, as they are: every path in them relative, the system files naming
    their FMUs ../../fmus/<file> as the shipped ones do.  The folder's fmus.toml (its shared
    config: fltrack.ssp.files.FOLDER_CONFIG) says where those are: fltrack's FMU folder (what
    fltrack build writes, wherever the fltrack that runs them keeps it), so the folder keeps
    working when it is moved or copied, and when fltrack's own folder moves."""
    from ..ssp.files import FOLDER_CONFIG, FOLDER_CONFIG_TEXT
    dest = Path(args.dir)
    files = sorted(p for p in SCENARIO_DIR.rglob("*") if p.is_file() and p.suffix in
                   (".toml", ".ssd", ".ssv"))
    targets = [dest / p.relative_to(SCENARIO_DIR) for p in files]
    existing = [t for t in targets + [dest / FOLDER_CONFIG] if t.exists()]
    if existing and not args.force:
        raise MasterError(f"{dest} already holds scenario files ({len(existing)}, e.g. "
                          f"{existing[0]}): pass --force to replace them, or init another folder")
    from ..studies.output import write_text
    for src, target in zip(files, targets):
        target.parent.mkdir(parents=True, exist_ok=True)
        write_text(target, src.read_text())
    write_text(dest / FOLDER_CONFIG, FOLDER_CONFIG_TEXT)
    say(f"wrote {len(targets)} scenario files and {dest / FOLDER_CONFIG} (their FMUs: "
        f"fltrack's, now {FMU_DIR}) to {dest}; run one with "
        f"fltrack run {dest / 'case_iii.toml'}")
    return 0


def cmd_build(args):
    """The FMI 2.0 CS FMUs (fmus/), their FMI 3.0 ME + CS variants (fmus/fmi3/), the
    independent C plant (fmus/c_plant.fmu, needs gcc) and the blocks compiled from their
    cores (fmus/compiled/ FMI 2.0 and fmus/compiled/fmi3/ FMI 3.0, the registry's compiled
    blocks; needs casadi and gcc).  What it cannot build (no gcc, no CasADi, a platform's
    cross compiler missing) is skipped with its reason, and the last line says how many of
    the asked FMUs it built and what the rest needs: a partial set is never silent."""
    from ..build.c_plant import CBuildError, build_c_plant
    from ..build.fmi2 import build_all
    from ..build.fmi3 import build_all3
    out = Path(args.out)
    compiled = not (args.fmi2_only or args.no_compiled)
    if compiled:  # a bad --platforms is refused before anything is built
        _compiled_platforms(getattr(args, "platforms", None))
    built, skipped = [], []
    for path in build_all(out):
        print(f"built {path}")
        built.append(path)
    if not args.fmi2_only:
        for path in build_all3(out / "fmi3"):
            print(f"built {path}")
            built.append(path)
        try:
            path = build_c_plant(out)
            print(f"built {path}")
            built.append(path)
        except CBuildError as exc:  # the C plant is optional for everything but its tests
            print(f"skipped {out / 'c_plant.fmu'}: {exc}", file=sys.stderr)
            skipped.append((1, str(exc)))
        if compiled:
            b, s = _build_compiled(out, getattr(args, "platforms", None))
            built += b
            skipped += s
    print(build_summary(out, len(built), skipped))
    return 0


def build_summary(out, built: int, skipped) -> str:
    """The last line of ``fltrack build``: how many FMUs it wrote into out and, when it
    skipped some ((count, why) each), how many and why, once per reason."""
    if not skipped:
        return f"built {built} FMUs into {out}"
    reasons = {}
    for n, why in skipped:
        reasons[why] = reasons.get(why, 0) + n
    total = built + sum(reasons.values())
    return (f"built {built} of {total} FMUs into {out}; skipped "
            + "; ".join(f"{n}: {why}" for why, n in reasons.items())
            + " ('fltrack list fmus' shows which)")


def compiled_prerequisite() -> str | None:
    """Why the compiled blocks cannot be generated here (CasADi missing: the [compiled]
    extra), or None."""
    from ..blocks import COMPILED_EXTRA, has_casadi
    if not has_casadi():
        return f"the compiled FMUs are generated with CasADi, which is not installed: {COMPILED_EXTRA}"
    return None


def _build_compiled(out, platforms):
    """The blocks compiled from their cores (needs casadi and gcc; docs/compiled.md), with
    binaries for the platforms asked (--platforms), or every one whose cross compiler is
    here: says which it builds and which it skips and why.  Returns (built paths,
    [(count, why)] of the FMUs skipped)."""
    from ..build.c_plant import CBuildError
    from ..build.compiled import COMPILED_BLOCKS, build_compiled, build_compiled3
    targets = [(b, build, folder) for b in COMPILED_BLOCKS
               for build, folder in ((build_compiled, out / "compiled"),
                                     (build_compiled3, out / "compiled" / "fmi3"))]
    chosen, skipped = _compiled_platforms(platforms)
    why = skipped if chosen is None else compiled_prerequisite()
    if why:   # one line for the whole compiled set, not one per FMU
        print(f"skipped {out / 'compiled'} ({len(targets)} compiled FMUs): {why}",
              file=sys.stderr)
        return [], [(len(targets), why)]
    print("compiled blocks for " + ", ".join(p.name for p in chosen))
    for name, reason in skipped:
        print(f"skipped platform {name}: {reason}", file=sys.stderr)
    built, failed = [], []
    for b, build, folder in targets:
        try:
            path = build(b, folder, platforms=[p.name for p in chosen])
            print(f"built {path}")
            built.append(path)
        except CBuildError as exc:
            print(f"skipped {folder / (b + '.fmu')}: {exc}", file=sys.stderr)
            failed.append((1, str(exc)))
    return built, failed


def cmd_pack(args):
    """A self-contained .ssp of a scenario: FMUs inside, all parameter values inline."""
    from ..master.optional import effective_for_packing
    from ..ssp import packed, ssd_bytes, write_ssp
    from ..studies.scenario import load_scenario, with_options
    scenario = with_options(load_scenario(args.scenario), allow_external=args.allow_external)
    ex = scenario.experiment
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}.ssp")
    fresh_file(out, args.force)   # (before the FMUs are looked at: the cheaper refusal first)
    sysdef = scenario.system_def()
    for comp in sysdef.components:
        if not comp.path.is_file():
            where = f"{comp.origin}: " if comp.origin else ""
            raise MasterError(f"{where}component '{comp.name}': "
                              + not_a_file(comp.path, "component source"))
    sysdef, notes = effective_for_packing(sysdef, scenario.parameter_sets(), scenario.record)
    for note in notes:
        say(f"  {note}")
    system, resources = packed(sysdef, (), ex.start, ex.stop)
    write_ssp(out, ssd_bytes(system, step=ex.step), resources)
    print(f"wrote {out}")
    return 0


def cmd_container(args):
    """The whole loop of a scenario as one FMI 2 CS FMU (fmpy's container binary)."""
    from ..studies.scenario import load_scenario, with_options
    from ..toolchains.container import build_container
    scenario = with_options(load_scenario(args.scenario), step=args.step)
    ex = scenario.experiment
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}_container.fmu")
    fresh_file(out, args.force)
    build_container(scenario.system_def(), scenario.parameter_sets(), ex.step, out,
                    record=scenario.record, start=ex.start, stop=ex.stop)
    print(f"wrote {out} (Jacobi, h = {ex.step:g} s; run it with fmpy.simulate_fmu)")
    return 0


def cmd_refs(args):
    """Regenerate the cross-check folders (crosscheck/<model>/) from the built FMUs."""
    from ..blocks import BLOCKS
    from ..build.ref_results import write_crosscheck
    for block in BLOCKS:
        fmu = Path(args.fmus) / block.fmu_file
        if not fmu.is_file():
            hint = ("" if built_by_fltrack(fmu) else
                    f" (the references come from fltrack's own FMUs: 'fltrack build --out {args.fmus}')")
            raise MasterError(not_found(fmu, f"FMU of block '{block.name}'") + hint)
        print(f"wrote {write_crosscheck(block.name, fmu, args.out)}")
    return 0


def cmd_systems(args):
    from ..ssp.quadrotor import write_quadrotor_c
    from ..ssp.vehicles import write_vehicles
    out = Path(args.out)
    for p in write_vehicles(out) + write_quadrotor_c(out / "quadrotor_c", scenario_dir=out):
        print(f"wrote {p}")
    return 0


def cmd_formation(args):
    from ..ssp.formation import make_formation, write_formation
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
    from ..build.docs import write_interface_docs, write_wiring_docs
    print(f"wrote {write_interface_docs(Path(args.out))}")
    print(f"wrote {write_wiring_docs(Path(args.wiring))}")
    return 0


def cmd_check(args):
    """Every compliance gate (fmpy validate, fmutool -check, the audit, the masters' rules,
    the live probe) on each FMU, every finding graded error or warning
    (fltrack.toolchains.compliance).  Exit status 1 if any FMU has an error."""
    from ..toolchains.compliance import errors, findings, report
    fmus, problem = fmus_in(args.dir, "check")
    if problem:
        print(problem, file=sys.stderr)
        return 1
    bad = 0
    for f in fmus:
        found = findings(f)
        lines = report(f, found)
        print("\n".join(lines + [_platforms_line(f)]))
        bad += bool(errors(found))
    if len(fmus) > 1:
        print(f"{len(fmus)} FMUs, {bad} with errors")
    return 1 if bad else 0


def _compiled_platforms(platforms):
    """(platforms, skipped) of --platforms (comma-separated; None: the portable set), or
    (None, why) when the host compiler is missing; a platform asked for that cannot be
    built is the user's error (MasterError)."""
    from ..build.c_plant import CBuildError
    from ..build.platforms import resolve
    names = None if not platforms else [n.strip() for n in platforms.split(",") if n.strip()]
    try:
        return resolve(names)
    except CBuildError as exc:
        if names is not None:
            raise MasterError(f"--platforms {platforms}: {exc}") from None
        return None, str(exc)


def _platforms_line(path):
    """'  platforms: linux64, win64, aarch64-linux; C sources' -- the binary folders of an FMU
    (and whether it carries C sources), or why it has none."""
    import zipfile

    from ..build.platforms import fmu_platforms
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except (OSError, zipfile.BadZipFile):
        return "  platforms: none (not a zip archive)"
    found = fmu_platforms(names)
    sources = any(n.startswith("sources/") and n.endswith(".c") for n in names)
    return ("  platforms: " + (", ".join(found) or "no binaries")
            + ("; C sources" if sources else ""))


def cmd_validate(args):
    from fmpy.validation import validate_fmu
    fmus, problem = fmus_in(args.dir, "validate")
    if problem:
        print(problem, file=sys.stderr)
        return 1
    bad = 0
    for f in fmus:   # every FMU reported, a broken one included
        problems = _validation_problems(f, validate_fmu)
        print(f"{f}: " + ("ok" if not problems else f"{len(problems)} problem(s)"))
        for p in problems:
            print(f"  {p}")
        bad += bool(problems)
    return 1 if bad else 0


def cmd_report(args):
    """report.md and report.html of a run's folder (fltrack.studies.report), written again."""
    from ..studies.report import ReportError, write_report
    try:
        paths = write_report(args.dir)
    except ReportError as exc:
        raise MasterError(str(exc)) from None
    except OSError as exc:
        raise MasterError(f"cannot write the report into {args.dir}: {exc.strerror or exc}") from None
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_swap(args):
    """fltrack swap (fltrack.studies.swap: its parser is the command line's, its work loads
    when it runs)."""
    from ..studies.swap import command
    return command(args)


def _validation_problems(path, validate_fmu) -> list:
    """fmpy's validation problems of one FMU; a file that is no FMU fltrack reads (no zip,
    no model description, no or another FMI version) is one problem saying so, and a failure
    of fmpy's validator itself is a problem naming it (never a traceback)."""
    from ..master.model_info import description_problem
    problem = description_problem(path)
    if problem:
        return [problem]
    try:
        return list(validate_fmu(str(path)))
    except Exception as exc:   # fmpy's validator on a malformed file
        return [f"fmpy's validator failed on it: {type(exc).__name__}: {exc}"]
