"""The commands that write or check files: ``fltrack init | build | pack | container | refs |
systems | formation | docs | check | validate``."""
import sys
from pathlib import Path

from ..blocks import (FMU_DIR, FMU_SOURCE_DIR, RESULTS_DIR, SCENARIO_DIR, built_by_fltrack,
                      not_found)
from ..master import MasterError
from .common import fmus_in, fresh_file, say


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
    from ..studies.output import write_text
    for src, target in zip(files, targets):
        target.parent.mkdir(parents=True, exist_ok=True)
        text = src.read_text()
        if src.suffix == ".ssd":    # ../../fmus/ is fltrack's FMU folder from scenarios/<system>/
            text = text.replace('source="../../fmus/', f'source="{FMU_DIR.as_posix()}/')
        write_text(target, text)
    say(f"wrote {len(targets)} scenario files to {dest} (FMUs from {FMU_DIR}); run one with "
         f"fltrack run {dest / 'case_iii.toml'}")
    return 0


def cmd_build(args):
    """The FMI 2.0 CS FMUs (fmus/), their FMI 3.0 ME + CS variants (fmus/fmi3/), the
    independent C plant (fmus/c_plant.fmu, needs gcc) and the blocks compiled from their
    cores (fmus/compiled/ FMI 2.0 and fmus/compiled/fmi3/ FMI 3.0, the registry's compiled
    blocks; needs casadi and gcc)."""
    from ..build.c_plant import CBuildError, build_c_plant
    from ..build.fmi2 import build_all
    from ..build.fmi3 import build_all3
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
        from ..build.compiled import COMPILED_BLOCKS, build_compiled, build_compiled3
        for b in () if args.no_compiled else COMPILED_BLOCKS:
            for build, folder in ((build_compiled, out / "compiled"),
                                  (build_compiled3, out / "compiled" / "fmi3")):
                try:
                    print(f"built {build(b, folder)}")
                except CBuildError as exc:
                    print(f"skipped {folder / (b + '.fmu')}: {exc}", file=sys.stderr)
    return 0


def cmd_pack(args):
    """A self-contained .ssp of a scenario: FMUs inside, all parameter values inline."""
    from ..master.optional import effective_for_packing
    from ..ssp import packed, ssd_bytes, write_ssp
    from ..studies.scenario import load_scenario, with_options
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
        say(f"  {note}")
    system, resources = packed(sysdef, (), ex.start, ex.stop)
    out = Path(args.out or RESULTS_DIR / f"{scenario.name}.ssp")
    fresh_file(out, args.force)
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
        print("\n".join(report(f, found)))
        bad += bool(errors(found))
    if len(fmus) > 1:
        print(f"{len(fmus)} FMUs, {bad} with errors")
    return 1 if bad else 0


def cmd_validate(args):
    from fmpy.validation import validate_fmu
    fmus, problem = fmus_in(args.dir, "validate")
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
