"""``fltrack swap SCENARIO COMPONENT=PATH.fmu ... [--out DIR]``: bring your own block
(docs/byo_block.md).

Writes a new scenario -- TOML, SystemStructure.ssd, the parameter sets -- with each named
component's source replaced by the given FMU, copied beside the system file (so the scenario
is self-contained and inside the system file's source confinement: fltrack.ssp.files), and
the component annotated with the block contract it implements (``org.fltrack.contract``).
Before anything is written the FMU is checked against that contract -- the component's own
annotation, else the block of the FMU it replaces (its modelName), else the block of the
component's name in the vehicle table:

* FMI version (2.0, 3.x) and kinds (Co-Simulation, Model Exchange; an ME-only FMU gets
  ``interface = "me"`` in the scenario's [components.<name>] table),
* every core variable present, with the contract's causality, type and a variability that
  can take the scenario's values; units compared by their definitions
  (fltrack.master.units): other dimensions refused, another factor noted (converted at run
  time), no unit noted (passed unchanged),
* the optional extensions it lacks, and whether the scenario uses them (then refused:
  fltrack.master.optional),
* start values that differ from the contract's or the scenario's,

then the whole new system is checked as ``fltrack run`` checks it (wiring.check_coupling).
The report is printed and written as swap.txt and swap.json beside the scenario.  A refusal
is one line, exit 2, nothing written.
"""
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..blocks import FMU_DIR, RESULTS_DIR, UnknownBlock, by_model_name
from ..blocks import block as get_block
from ..master.errors import MasterError, suggest
from ..master.model_info import model_info_from_fmu
from ..master.optional import contract_interface, effective_system
from ..master.system import model_infos
from ..master.units import UnitError, contract_unit, conversion, describe
from ..master.wiring import check_coupling, default_record, equals_start
from ..ssp import SspError, component_parameters, ssd_bytes, write_files
from .scenario import load_scenario


@dataclass
class SwapReport:
    scenario: Path                              #: the scenario TOML written
    lines: list = field(default_factory=list)   #: the report, as printed
    data: dict = field(default_factory=dict)    #: the report, as swap.json


def command(args):
    """A scenario with components' FMUs replaced, checked against their block contracts
    (docs/byo_block.md)."""
    report = swap(args.scenario, parse_pairs(args.pairs), args.out, args.force)
    print("\n".join(report.lines), flush=True)
    return 0


def parse_pairs(pairs):
    """{component: Path} of 'COMPONENT=PATH.fmu' arguments (MasterError naming a bad one)."""
    out = {}
    for text in pairs:
        comp, eq, path = text.partition("=")
        if not eq or not comp.strip() or not path.strip():
            raise MasterError(f"swap: {text!r}: expected COMPONENT=PATH.fmu")
        if comp.strip() in out:
            raise MasterError(f"swap: component '{comp.strip()}' named twice")
        out[comp.strip()] = Path(path.strip())
    return out


def contract_for(comp, current):
    """(block name, Interface) the component implements: its annotation, else the block of
    the FMU it names (by modelName), else the block of its name in the vehicle table -- of
    the vehicle whose blocks the other components' FMUs are (current: {component:
    ModelInfo} of the system as it is)."""
    iface = contract_interface(comp)
    if iface is not None:
        return comp.contract[0], iface
    b = by_model_name(current[comp.name].model_name) if comp.name in current else None
    if b is None:
        from ..ssp.vehicles import VEHICLES

        def fits(v):    # how many components' FMUs are this vehicle's blocks
            return sum(1 for c, blk in v.blocks.items() if c in current
                       and current[c].model_name == get_block(blk).model_name)
        vehicles = [v for v in VEHICLES.values() if comp.name in v.blocks]
        best = max(vehicles, key=fits, default=None)   # ties: the table's first
        name = best.blocks[comp.name] if best is not None else None
        try:
            b = get_block(name or comp.name)
        except UnknownBlock:
            raise MasterError(f"swap: component '{comp.name}': no block contract known for it "
                              "(no org.fltrack.contract annotation, its FMU is not fltrack's and "
                              "no vehicle has a component of that name)",
                              component=comp.name) from None
    return b.name, b.interface


def check_fmu(comp_name, path, block, iface, params):
    """(report lines, data, ME-only?) of the FMU at path against the block contract iface;
    MasterError (one line) where it cannot implement it."""
    where = f"swap: component '{comp_name}': {path}"
    info = model_info_from_fmu(path)
    version = info.fmi_version
    if version != "2.0" and not version.startswith("3."):
        raise MasterError(f"{where} is an FMI {version} FMU; fltrack runs FMI 2.0 and 3.0",
                          component=comp_name)
    if not (info.can_cs or info.can_me):
        raise MasterError(f"{where} declares neither Co-Simulation nor Model Exchange",
                          component=comp_name)
    kinds = [k for k, ok in (("Co-Simulation", info.can_cs), ("Model Exchange", info.can_me)) if ok]
    lines = [f"{comp_name}: {path.name} (modelName {info.model_name}, FMI {version}, "
             f"{' + '.join(kinds)}) against the {block} contract version {iface.version}"]
    missing = [v.name for v in iface.core if v.name not in info.variables]
    if missing:
        raise MasterError(f"{where} lacks {len(missing)} core variable(s) of the {block} contract "
                          f"(version {iface.version}): {', '.join(missing[:6])}"
                          f"{', ...' if len(missing) > 6 else ''}", component=comp_name,
                          variable=missing[0])
    no_unit, converted, starts, set_by = [], [], [], []
    for cv in iface.variables:
        v = info.variables.get(cv.name)
        if v is None:
            continue
        w = f"{where}: variable '{cv.name}'"
        if v.causality != cv.causality:
            raise MasterError(f"{w} has causality '{v.causality}', the contract's is "
                              f"'{cv.causality}'", component=comp_name, variable=cv.name)
        if v.type != cv.type and not (cv.type == "Integer" and v.type == "Enumeration"):
            raise MasterError(f"{w} is {v.fmi_type or v.type}, the contract's is {cv.type}",
                              component=comp_name, variable=cv.name)
        if cv.causality in ("parameter", "input") and v.variability == "constant":
            raise MasterError(f"{w} is a constant: the scenario cannot set it",
                              component=comp_name, variable=cv.name)
        if cv.type == "Real" and cv.unit:
            try:
                conv, warn = conversion(v.unit_def, contract_unit(cv.unit))
            except UnitError:
                raise MasterError(f"{w} is in {describe(v.unit_def)}, the contract's in "
                                  f"{cv.unit}: different dimensions", component=comp_name,
                                  variable=cv.name) from None
            if warn:
                no_unit.append(cv.name)
            elif not conv.identity:
                converted.append(f"{cv.name} ({v.unit} -> {cv.unit})")
        if cv.causality in ("parameter", "input") and v.start not in (None, ""):
            given = params.get(cv.name)
            if given is not None and not equals_start(v, given.value):
                set_by.append(f"{cv.name} {v.start} -> {given.value!r} ({given.origin})")
            elif given is None and not cv.at_start(v.start):
                starts.append(f"{cv.name}: FMU start {v.start}, the contract's {cv.start!r} "
                              "(the scenario sets none: the FMU's start is used)")
    absent = {e: [v.name for v in iface.extension_variables(e) if v.name not in info.variables]
              for e in iface.extensions}
    absent = {e: names for e, names in absent.items() if names}
    lines.append(f"  core: all {len(iface.core)} variables present")
    for e in iface.extensions:
        n = len(iface.extension_variables(e))
        gone = absent.get(e, [])
        lines.append(f"  extension {e}: " + ("present" if not gone else
                                             "absent" if len(gone) == n else
                                             f"partly absent ({len(gone)} of {n})"))
    if converted:
        lines.append(f"  units converted at every exchange: {', '.join(converted)}")
    if no_unit:
        lines.append(f"  {len(no_unit)} variable(s) without a unit definition: values passed "
                     f"unchanged ({', '.join(no_unit[:3])}{', ...' if len(no_unit) > 3 else ''})")
    if set_by:
        lines.append(f"  {len(set_by)} start value(s) differ from the scenario's values, which "
                     f"are set: {'; '.join(set_by[:3])}{'; ...' if len(set_by) > 3 else ''}")
    for s in starts:
        lines.append(f"  start value: {s}")
    me_only = not info.can_cs
    if me_only:
        lines.append("  Model Exchange only: the scenario gets interface = \"me\" (the master "
                     "integrates it over each step)")
    data = {"fmu": str(path), "model_name": info.model_name, "fmi_version": version,
            "kinds": kinds, "block": block, "contract_version": iface.version,
            "absent_extensions": absent, "units_converted": converted,
            "no_unit": no_unit, "start_values_set": set_by,
            "start_values_unset": starts, "me_only": me_only}
    return lines, data, me_only


def swap(scenario_ref, pairs: dict, out=None, force=False) -> SwapReport:
    """Check and write the swapped scenario (see the module docstring)."""
    sc = load_scenario(scenario_ref)
    system = sc.system_def()
    for name, path in pairs.items():
        if system.component(name) is None:
            raise MasterError(f"swap: the system {sc.system.name} has no component '{name}'"
                              f"{suggest(name, [c.name for c in system.components])}",
                              component=name)
        if not path.is_file():
            raise MasterError(f"swap: component '{name}': FMU {path} not found", component=name)
        if path.suffix != ".fmu":
            raise MasterError(f"swap: component '{name}': {path} is not an .fmu file",
                              component=name)
    try:
        params = component_parameters(system, sc.parameter_sets())
    except SspError as exc:
        raise MasterError(str(exc)) from None
    current = model_infos(system)
    lines, data = [f"swap into scenario {sc.name} ({sc.path})"], {"scenario": str(sc.path),
                                                                  "components": {}}
    components = {k: dict(v) for k, v in sc.components.items()}
    for name, path in pairs.items():
        comp = system.component(name)
        block, iface = contract_for(comp, current)
        more, d, me_only = check_fmu(name, path.resolve(), block, iface, params.get(name, {}))
        lines += more
        data["components"][name] = d
        comp.path, comp.contract = path.resolve(), (block, iface.version)
        if me_only:     # (a scenario's interface = "cs" cannot stand for an ME-only FMU)
            components.setdefault(name, {})["interface"] = "me"
        elif components.get(name, {}).get("interface") == "me" and not model_info_from_fmu(
                path).can_me:
            raise MasterError(f"swap: component '{name}': the scenario steps it as Model "
                              f"Exchange (interface = \"me\") but {path} has no Model Exchange",
                              component=name)
    infos = {**current, **{n: model_info_from_fmu(system.component(n).path) for n in pairs}}
    record = default_record(system, infos) + list(sc.record)
    eff = effective_system(system, infos, params, record)   # refuses a used extension
    check_coupling(system, infos, params, record, sc.coupling.get("no_feedthrough", ()))
    for n, status in eff.extensions.items():
        data["components"].setdefault(n, {})["extensions"] = status
    lines += [f"  {n}" for n in eff.notes]
    return _write(sc, eff.system, components, pairs, Path(out) if out else
                  RESULTS_DIR / f"{sc.name}_swapped", force, lines, data)


def _write(sc, system, components, pairs, out, force, lines, data):
    """The new scenario's files, all at once (write_files: nothing overwritten without force)."""
    files, taken = {}, {}

    def beside(src, prefix):
        src = Path(src).resolve()
        name = src.name
        while name in taken and taken[name] != src:
            name = f"{prefix}_{name}"
        taken[name] = src
        files[out / name] = src.read_bytes()
        return name

    for comp in system.components:
        if comp.name in pairs or not comp.path.resolve().is_relative_to(FMU_DIR.resolve()):
            comp.source = beside(comp.path, comp.name)
        else:
            comp.source = comp.path.resolve().as_posix()
    bindings = [(system.name, system.parameters)] if system.parameters else ()
    files[out / "SystemStructure.ssd"] = ssd_bytes(system, bindings)
    raw = tomllib.loads(sc.path.read_text())
    raw["system"] = "SystemStructure.ssd"
    raw["parameter_sets"] = [beside(f, "set") for f in sc.parameter_files]
    raw.pop("allow_external", None)
    swapped = ", ".join(f"{n} = {p.name}" for n, p in pairs.items())
    raw["description"] = f"{raw.get('description', sc.name)} [swapped: {swapped}]"
    if components:
        raw["components"] = components
    toml = out / f"{sc.name}_swapped.toml"
    files[toml] = (f"# written by fltrack swap from {sc.path} ({swapped}); the check's "
                   f"report: swap.txt\n" + _toml(raw)).encode()
    lines.append(f"wrote {toml} (run it: fltrack run {toml}; fltrack verify {toml})")
    files[out / "swap.txt"] = ("\n".join(lines) + "\n").encode()
    files[out / "swap.json"] = (json.dumps(data, indent=2) + "\n").encode()
    try:
        write_files(files, force=force)
    except SspError as exc:
        raise MasterError(f"swap: {exc}") from None
    load_scenario(toml).system_def()   # what `fltrack run` reads: it must take it as is
    return SwapReport(toml, lines, data)


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise MasterError(f"swap: cannot write {v!r} into the scenario TOML")


def _toml(data, prefix=""):
    """A TOML text of a scenario's data (scalars and lists first, then the tables)."""
    out = [f"{k if k.isidentifier() else json.dumps(k)} = {_value(v)}"
           for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            key = f"{prefix}{k if k.replace('_', '').isalnum() else json.dumps(k)}"
            if any(not isinstance(x, dict) for x in v.values()) or not v:
                out.append(f"\n[{key}]")
            out.append(_toml(v, key + ".").strip("\n"))
    return "\n".join(x for x in out if x) + "\n"
