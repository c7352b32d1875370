"""The one decision on optional variables an FMU lacks (issue 20, docs/byo_block.md).

A component whose system file names the block contract it implements (the SSP annotation
``org.fltrack.contract``: ``ComponentDef.contract = (block, version)``) may lack every
variable of an optional extension of that block's interface (``Var.extension``,
fltrack/contract.py) -- a core-only FMU, exported by another tool from the paper's
interface.  :func:`effective_system` takes the system, the models and the parameter values
and returns the system every master and command runs:

* an absent optional variable the scenario leaves at its start value (or whose extension is
  inert, ``Interface.inert``) is dropped -- its connector, its binding, its connections and
  its record entry -- and the extension is reported as assumed inert
  (``Effective.extensions``: ``{"plant": {"actuator_limits": "absent: assumed inert"}}``);
* an absent optional variable set away from its start value while its extension is not inert
  is refused before anything is loaded, naming the component, the extension, the variable,
  the value and the scenario line (``Parameter.origin``);
* a connection from or to an absent optional variable is dropped where that is inert on both
  ends' terms (the other end an output nobody then reads, or an input of an inert extension
  of a contracted component, left at its start value), else refused naming it;
* an absent core variable is refused naming it and the contract.

A component without the annotation is checked as before (``wiring.check_coupling`` refuses
every variable its FMU lacks).  Called by ``check_coupling`` (co-simulation, coupled model
exchange, the monolithic reference, verify, the container FMU, the C host) and by
``fltrack pack`` (so the packed .ssp, which libcosim and ecos run, declares none of the
dropped connectors and bindings).
"""
import copy
from dataclasses import dataclass, field

from .errors import MasterError, suggest

INERT = "absent: assumed inert"


@dataclass
class Effective:
    """What :func:`effective_system` returns."""
    system: object                 #: the SystemDef with the absent optional items dropped
    parameters: dict               #: {component: {variable: Parameter}}, likewise
    record: list                   #: the record entries kept ("component.variable")
    #: {component: {extension: status}} of every extension some variable of which is absent
    extensions: dict = field(default_factory=dict)
    #: one line each for the console: what was assumed, what was dropped
    notes: list = field(default_factory=list)


def contract_interface(comp):
    """The Interface of the block contract a component names (None: it names none); a
    contract of an unknown block or of another version is refused naming both."""
    if comp.contract is None:
        return None
    from ..blocks import UnknownBlock, block
    name, version = comp.contract
    try:
        iface = block(name).interface
    except UnknownBlock as exc:
        raise MasterError(f"{comp.origin}: component '{comp.name}': contract annotation: {exc}",
                          component=comp.name) from None
    if int(version) != iface.version:
        raise MasterError(f"{comp.origin}: component '{comp.name}' implements the {name} "
                          f"contract version {version}, this fltrack knows version "
                          f"{iface.version}", component=comp.name)
    return iface


def _show(value):
    return str(value).lower() if isinstance(value, bool) else repr(value)


def effective_system(system, infos: dict, parameters: dict, record=()) -> Effective:
    """The system with the absent-but-inert optional connectors, bindings, connections and
    record entries dropped (see the module docstring); MasterError for what cannot be."""
    ifaces = {c.name: contract_interface(c) for c in system.components}
    absent = {}     # component -> {variable: extension}
    for comp in system.components:
        iface, info = ifaces[comp.name], infos.get(comp.name)
        if iface is None or info is None:
            continue
        names = ([c.name for c in comp.connectors] + list(parameters.get(comp.name, {}))
                 + [e for con in system.connections for elem, e in
                    ((con.start_element, con.start_connector), (con.end_element, con.end_connector))
                    if elem == comp.name]
                 + [r.partition(".")[2] for r in record if r.partition(".")[0] == comp.name])
        # every optional variable the FMU lacks counts (a swapped system file names none of
        # them, yet the run still says which extension it assumes inert)
        names += [v.name for v in iface.variables if v.extension is not None]
        for name in dict.fromkeys(names):
            if name in info.variables or name not in iface.index:
                continue     # present, or no contract variable: check_coupling judges it
            var = iface.var(name)
            if var.extension is None:
                raise MasterError(f"{comp.origin}: component '{comp.name}': the FMU has no "
                                  f"variable '{name}'{suggest(name, info.variables)}, a core "
                                  f"variable of the {comp.contract[0]} "
                                  f"contract (version {comp.contract[1]}): every FMU that "
                                  "implements the block must have it",
                                  component=comp.name, variable=name)
            absent.setdefault(comp.name, {})[name] = var.extension
    if not absent:
        return Effective(system, parameters, list(record))
    extensions, notes, inert = {}, [], {}
    for comp_name, missing in absent.items():
        iface, params = ifaces[comp_name], parameters.get(comp_name, {})
        for ext in dict.fromkeys(missing.values()):
            ext_vars = iface.extension_variables(ext)
            values = {v.name: params[v.name].value for v in ext_vars if v.name in params}
            inert[(comp_name, ext)] = ok = iface.inert(ext, values)
            gone = [v.name for v in ext_vars if missing.get(v.name) == ext]
            switch = iface.extensions[ext].switch
            # an absent variable set away from its start: refused (the switch named first)
            for v in sorted(ext_vars, key=lambda v: v.name != switch):
                if v.name in gone and v.name in values and not ok and not v.at_start(values[v.name]):
                    p = params[v.name]
                    raise MasterError(
                        f"{p.origin or system.path}: component '{comp_name}' has no optional "
                        f"extension '{ext}' (its FMU lacks '{v.name}'), but the scenario sets "
                        f"{v.name} = {_show(p.value)} (start {_show(v.start)}): refused before "
                        "stepping", component=comp_name, variable=v.name)
            if ok:
                status = INERT if len(gone) == len(ext_vars) else (
                    f"partly absent ({len(gone)} of {len(ext_vars)} variables): assumed inert")
            else:
                status = (f"partly absent ({', '.join(gone[:3])}"
                          f"{', ...' if len(gone) > 3 else ''}): the FMU's own values")
            extensions.setdefault(comp_name, {})[ext] = status
            notes.append(f"{comp_name}: optional extension '{ext}' {status}")

    def gone(elem, var):
        return var in absent.get(elem, {})

    out = copy.deepcopy(system)
    connections = []
    for con in system.connections:
        ends = [(con.start_element, con.start_connector), (con.end_element, con.end_connector)]
        missing_ends = [e for e in ends if gone(*e)]
        if not missing_ends:
            connections.append(con)
            continue
        for elem, var in missing_ends:
            ext = absent[elem][var]
            if not inert[(elem, ext)]:
                raise MasterError(f"{con.origin}: connection {con}: component '{elem}' has no "
                                  f"variable '{var}' of its optional extension '{ext}', which the "
                                  "scenario switches on: refused", component=elem, variable=var)
        for elem, var in ends:
            if gone(elem, var):
                continue
            v = infos[elem].variables.get(var) if elem in infos else None
            if v is None or v.causality != "input":
                continue      # an output nobody reads now, or check_coupling refuses it
            iface = ifaces.get(elem)
            ext = iface.var(var).extension if iface is not None and var in iface.index else None
            if ext is None or not iface.inert(ext, {n: p.value for n, p in
                                                    parameters.get(elem, {}).items()}):
                a, av = missing_ends[0]
                raise MasterError(f"{con.origin}: connection {con}: '{a}.{av}' is absent "
                                  f"(optional extension '{absent[a][av]}' of '{a}'), but it "
                                  f"drives '{elem}.{var}', which is not an input of an inert "
                                  "optional extension: refused", component=elem, variable=var)
        notes.append(f"connection {con} dropped ({', '.join(f'{e}.{v}' for e, v in missing_ends)} "
                     "absent)")
    out.connections = connections
    for comp in out.components:
        drop = absent.get(comp.name, {})
        comp.connectors = [c for c in comp.connectors if c.name not in drop]
        comp.parameters = {k: p for k, p in comp.parameters.items() if k not in drop}
    out.parameters = {k: p for k, p in system.parameters.items()
                      if not gone(*k.partition(".")[::2])}
    params = {comp: {k: p for k, p in ps.items() if not gone(comp, k)}
              for comp, ps in parameters.items()}
    kept = [r for r in record if not gone(*r.partition(".")[::2])]
    dropped = [r for r in record if gone(*r.partition(".")[::2])]
    if dropped:
        notes.append(f"not recorded (absent): {', '.join(dict.fromkeys(dropped))}")
    return Effective(out, params, kept, extensions, notes)


def effective_for_packing(system, parameter_sets=(), record=()):
    """The SystemDef `fltrack pack` writes: the effective system of the FMUs the system
    names with every component's final parameter values inline (its own bindings, the
    system's, then parameter_sets), the absent-but-inert optional connectors, bindings and
    connections dropped -- so the .ssp that libcosim and ecos run declares none of them.
    Returns (SystemDef, the notes of effective_system)."""
    from ..ssp import SspError, component_parameters
    from .system import model_infos
    try:
        params = component_parameters(system, parameter_sets)
    except SspError as exc:
        raise MasterError(str(exc)) from None
    eff = effective_system(system, model_infos(system), params, list(record))
    out = copy.deepcopy(eff.system)
    out.parameters = {}
    for comp in out.components:
        comp.parameters = dict(eff.parameters.get(comp.name, {}))
    return out, eff.notes
