"""The wiring check: a system's components, connections, parameters and record list
checked against the models before anything is instantiated (names, causality, types,
units by their definitions, inputs driven twice, parameter values), and the feedthrough
order the masters resolve the connections in.

Units: connected variables are compared through their unit definitions (base-unit
exponents, factor, offset; :mod:`fltrack.master.units`): different dimensions are refused
naming both sides, a different factor or offset is converted at every exchange, a side
without a unit (or with a name nobody defines) passes the value unchanged with a warning
(``Coupling.warnings``).  Parameter values given in another unit are converted the same way.

Feedthrough: an output depends directly on the inputs its ModelStructure entry lists; an
entry without ``dependencies`` means every input (the FMI rule).  A scenario may declare
outputs to have no feedthrough (``no_feedthrough``: the remedy for exporters that cannot
say so).  Components whose outputs depend on each other's in a cycle form an **algebraic
loop**; the order places each loop's members together (``Coupling.loops``) and the exchange
step solves it by iteration (:mod:`fltrack.master.exchange`).
"""
import dataclasses
import fnmatch
import heapq
from collections.abc import Iterable
from dataclasses import dataclass, field

from .errors import MasterError, suggest
from .model_info import ModelInfo
from .typed_io import RECORDABLE, value_refused
from .optional import effective_system
from .undriven import undriven_inputs
from .units import Conversion, UnitError, conversion, describe, parse_si

#: outputs recorded for every component that has them: vehicle, target and reference
#: positions (the interface contracts fix these names), then default diagnostics
ALWAYS_RECORDED = ("o_world", "target_pos", "ref_pos")
#: (R: the attitude, for attitude.png, so the paper's initial flip is visible in every run)
DEFAULT_RECORDED = ("y", "thrust", "torque_body", "Omega_body", "v_world", "R",
                    "orthonormality_error", "torque", "omega", "theta")  # the last 3: planar


@dataclass
class Link:
    """One input of a component and the output that drives it."""
    dst: str
    dst_var: str
    src: str
    src_var: str
    origin: str
    #: source value -> destination unit (units of different factor or offset); None: as is
    conversion: Conversion | None = None


@dataclass
class Coupling:
    order: list                      # component names, feedthrough (Gauss-Seidel) order
    links: dict                      # component -> [Link] (its driven inputs)
    fetch: dict                      # component -> [output names fetched every step]
    record: list                     # [(component, variable)] in CSV column order
    parameters: dict                 # component -> {variable: Parameter}
    #: algebraic loops: the components of each, consecutive in ``order``
    loops: list = field(default_factory=list)
    #: what the check let pass but a user should hear (units not declared, ...)
    warnings: list = field(default_factory=list)
    #: how each component's feedthrough was taken (for the run header)
    feedthrough_notes: list = field(default_factory=list)
    #: {component: {extension: status}}: optional extensions the FMUs lack, assumed inert
    #: (:func:`fltrack.master.optional.effective_system`; summary.json "extensions")
    extensions: dict = field(default_factory=dict)
    #: what the optional-variable decision assumed and dropped, one line each (the console)
    extension_notes: list = field(default_factory=list)
    #: {component: [input]}: inputs neither connected nor bound that the block may read
    #: (fltrack.master.undriven; each component's also a line of ``warnings``)
    undriven: dict = field(default_factory=dict)


def equals_start(v, value) -> bool:
    """True if value is the declared start value of the model variable v (a ModelVar: FMI 2
    and fmpy give the start as text), by v's type; False if v declares none."""
    start = v.start
    if start is None or start == "":
        return False
    try:
        if v.type == "Boolean":
            text = str(start).strip().lower()
            return text in ("true", "1", "false", "0") and (text in ("true", "1")) == bool(value)
        if v.type in ("Integer", "Enumeration"):
            return int(start) == int(value)
        return float(start) == float(value)
    except (TypeError, ValueError):
        return False


def check_coupling(system, infos: dict[str, ModelInfo], parameters: dict,
                   record: Iterable[str] = (), no_feedthrough: Iterable[str] = ()) -> "Coupling":
    """Check the whole system against the models before anything is instantiated.

    system: SystemDef; infos: {component: ModelInfo}; parameters: {component: {var: Parameter}};
    record: iterable of "component.variable"; no_feedthrough: "component.output" patterns
    (fnmatch: "plant.*") of outputs declared to depend on no input directly.  Returns a
    Coupling or raises MasterError.
    """
    names = [c.name for c in system.components]
    if not names:
        raise MasterError(f"{system.path}: the system has no components")
    # optional variables the FMUs lack: dropped where inert, refused where set (the one place)
    eff = effective_system(system, infos, parameters, list(record))
    system, parameters, record = eff.system, eff.parameters, eff.record
    warnings = []
    unchecked = {}    # (source, destination, why) -> source variables
    unset = {}        # (component, why) -> parameters whose given unit cannot be checked
    infos, notes = _apply_no_feedthrough(infos, no_feedthrough)
    for comp in system.components:
        info = infos[comp.name]
        for con in comp.connectors:
            v = info.variables.get(con.name) or info.arrays.get(con.name)
            where = f"{comp.origin}: component '{comp.name}' connector '{con.name}'"
            if v is None:
                raise MasterError(f"{where}: the FMU has no variable '{con.name}'"
                                  f"{suggest(con.name, _names(info))}",
                                  component=comp.name, variable=con.name)
            if con.kind in ("input", "output", "parameter") and con.kind != v.causality:
                raise MasterError(f"{where}: declared kind='{con.kind}' but the FMU variable has "
                                  f"causality '{v.causality}'", component=comp.name,
                                  variable=con.name)
            if con.type != v.type and not (con.type == "Enumeration" and v.type == "Integer"):
                raise MasterError(f"{where}: declared type {con.type} but the FMU variable is "
                                  f"{v.type}", component=comp.name, variable=con.name)
    links = {n: [] for n in names}
    driven = {}
    for con in system.connections:
        ends = []
        for elem, var in ((con.start_element, con.start_connector),
                          (con.end_element, con.end_connector)):
            if elem not in infos:
                raise MasterError(f"{con.origin}: connection {con}: no component named '{elem}'"
                                  f"{suggest(elem, infos)}", component=elem)
            v = infos[elem].variables.get(var)
            arr = infos[elem].arrays.get(var) if v is None else None
            if v is None and arr is None:
                raise MasterError(f"{con.origin}: connection {con}: component '{elem}' has no "
                                  f"variable '{var}'{suggest(var, _names(infos[elem]))}",
                                  component=elem, variable=var)
            ends.append((elem, var, v, arr))
        arrs = [e[3] for e in ends]
        if any(a is not None for a in arrs):
            # an FMI 3 array to an array of the same shape: element by element
            (a, av, _, a_arr), (b, bv, _, b_arr) = ends
            if a_arr is None or b_arr is None or a_arr.shape != b_arr.shape:
                shape = lambda x: "a scalar" if x is None else f"an array of shape {x.shape}"
                raise MasterError(f"{con.origin}: connection {con}: '{a}.{av}' is {shape(a_arr)} "
                                  f"but '{b}.{bv}' is {shape(b_arr)}; whole arrays connect to "
                                  "arrays of the same shape (or connect elements: name[1])",
                                  component=b, variable=bv)
            pairs = [((a, x, infos[a].variables[x]), (b, y, infos[b].variables[y]))
                     for x, y in zip(a_arr.elements, b_arr.elements)]
        else:
            pairs = [tuple(e[:3] for e in ends)]
        for ends in pairs:
            _link(con, ends, links, driven, unchecked)
    for (a, b, why), names_ in unchecked.items():
        warnings.append(f"{len(names_)} connection(s) {a} -> {b}: {why}, so the units cannot be "
                        f"checked; values passed unchanged ({_shown(names_)})")
    # parameters: names, causality and types
    for comp, params in parameters.items():
        info = infos[comp]
        for var, p in params.items():
            v = info.variables.get(var)
            where = f"{p.origin or system.path}: parameter '{comp}.{var}'"
            if v is None and var in info.arrays:
                arr = info.arrays[var]
                raise MasterError(f"{where}: '{var}' is an array of shape {arr.shape}; give its "
                                  f"elements ({_shown(list(arr.elements))})", component=comp,
                                  variable=var)
            if v is None:
                raise MasterError(f"{where}: component '{comp}' has no variable '{var}'"
                                  f"{suggest(var, _names(info))}", component=comp, variable=var)
            if var in info.structural and not equals_start(v, p.value):
                users = [a.name for a in info.arrays.values() if var in a.structural]
                raise MasterError(f"{where}: '{var}' is a structural parameter (it fixes the "
                                  f"dimensions of {_shown(users)}); the masters run it at its "
                                  f"start value {v.start}, another value is not supported",
                                  component=comp, variable=var)
            if v.causality not in ("parameter", "input") or v.variability == "constant":
                raise MasterError(f"{where}: the variable has causality '{v.causality}' and cannot "
                                  "be given a value", component=comp, variable=var)
            if (comp, var) in driven:
                raise MasterError(f"{where}: the input is driven by a connection from "
                                  f"{driven[(comp, var)]} and cannot also be given a value",
                                  component=comp, variable=var)
            ok = (p.type == v.type or (p.type == "Enumeration" and v.type == "Integer")
                  or (p.type == "Integer" and v.type == "Real")
                  or (p.type == "Real" and v.type == "Integer"
                      and (isinstance(p.value, int) or (isinstance(p.value, float)
                                                        and p.value.is_integer()))))
            if not ok:
                raise MasterError(f"{where}: value of type {p.type} for a variable of type {v.type}",
                                  component=comp, variable=var)
            refused = value_refused(p.value, v, info.fmi_version)
            if refused:
                raise MasterError(f"{where}: {refused}", component=comp, variable=var)
            if p.unit and v.type == "Real" and p.unit != v.unit:
                given = parse_si(p.unit)
                try:
                    conv, warning = conversion(given, v.unit_def)
                except UnitError:
                    raise MasterError(f"{where}: value given in {describe(given)} but the "
                                      f"variable is in {describe(v.unit_def)}: different "
                                      "dimensions", component=comp, variable=var) from None
                if warning:
                    unset.setdefault((comp, _why_unchecked(given, v.unit_def)
                                      .replace("source", "value").replace("destination",
                                                                          "variable")),
                                     []).append(f"{comp}.{var}")
                if not conv.identity:
                    params[var] = dataclasses.replace(p, value=conv.apply(float(p.value)),
                                                      unit=v.unit)
    for (comp, why), names_ in unset.items():
        warnings.append(f"{len(names_)} parameter value(s) of {comp}: {why}, so the units "
                        f"cannot be checked; values set unchanged ({_shown(names_)})")
    undriven, lines = undriven_inputs(system, infos, links, parameters)
    warnings += lines
    # a value equal to the FMU's declared start value is not set: by FMI 2 and 3 the variable
    # has its start value after instantiation (and after fmiReset), so setting it changes
    # nothing -- and some exported FMUs refuse the call (CasADi 3.8.2's FMI 3 export returns
    # fmi3Fatal from fmi3SetBoolean: docs/toolchains.md)
    parameters = {comp: {var: p for var, p in params.items()
                         if not equals_start(infos[comp].variables[var], p.value)}
                  for comp, params in parameters.items()}
    # record list
    rec, recorded = [], set()
    for full in record:
        comp, dot, var = full.partition(".")
        if not dot or comp not in infos:
            raise MasterError(f"record: '{full}' names no component{suggest(comp, infos)}; use "
                              "component.variable", component=comp)
        info = infos[comp]
        arr = info.arrays.get(var) if var not in info.variables else None
        for elem in (arr.elements if arr is not None else (var,)):
            v = info.variables.get(elem)
            if v is None:
                raise MasterError(f"record: component '{comp}' has no variable '{var}'"
                                  f"{suggest(var, _names(info))}", component=comp,
                                  variable=var)
            if v.type not in RECORDABLE:
                raise MasterError(f"record: '{full}' is {v.fmi_type or v.type}; Real, Integer, "
                                  "Enumeration and Boolean variables are recorded",
                                  component=comp, variable=var)
            if (comp, elem) not in recorded:
                recorded.add((comp, elem))
                rec.append((comp, elem))
    fetch = {n: [] for n in names}
    fetched = set()   # (component, variable): a set, as a component may feed many inputs
    for comp, var in [(l.src, l.src_var) for n in names for l in links[n]] + rec:
        if (comp, var) not in fetched:
            fetched.add((comp, var))
            fetch[comp].append(var)
    order, loops = feedthrough_order(names, links, infos, fetch)
    for comp in names:
        undeclared = sorted(infos[comp].undeclared)
        if undeclared and any(l.dst_var for l in links[comp]):
            notes.append(f"{comp}: {len(undeclared)} output(s) without declared dependencies "
                         "depend on every input (FMI rule)")
    return Coupling(order, links, fetch, rec, parameters, loops, warnings, notes,
                    eff.extensions, eff.notes, undriven)


def _link(con, ends, links, driven, unchecked):
    """Check one connection (of two scalar ends: (component, variable, ModelVar)) and add
    its Link."""
    (a, av, a_var), (b, bv, b_var) = ends
    # SSP: start/end do not imply the direction; the causalities do
    if a_var.causality == "input" and b_var.causality == "output":
        (a, av, a_var), (b, bv, b_var) = (b, bv, b_var), (a, av, a_var)
    if a_var.causality != "output" or b_var.causality != "input":
        raise MasterError(f"{con.origin}: connection {con}: a connection must join an output "
                          f"to an input, but '{a}.{av}' is {a_var.causality!r} and '{b}.{bv}' "
                          f"is {b_var.causality!r}", component=b, variable=bv)
    if a_var.type != b_var.type:
        raise MasterError(f"{con.origin}: connection {con}: type mismatch, '{a}.{av}' is "
                          f"{a_var.type} but '{b}.{bv}' is {b_var.type}", component=b,
                          variable=bv)
    if a_var.type != "Real":
        raise MasterError(f"{con.origin}: connection {con}: only Real connections are "
                          f"supported, this one is {a_var.type}", component=b, variable=bv)
    try:
        conv, warning = conversion(a_var.unit_def, b_var.unit_def)
    except UnitError:
        raise MasterError(f"{con.origin}: connection {con}: unit mismatch, '{a}.{av}' is in "
                          f"{describe(a_var.unit_def)} but '{b}.{bv}' in "
                          f"{describe(b_var.unit_def)}: different dimensions",
                          component=b, variable=bv) from None
    if warning:
        unchecked.setdefault((a, b, _why_unchecked(a_var.unit_def, b_var.unit_def)),
                             []).append(f"{a}.{av}")
    if (b, bv) in driven:
        raise MasterError(f"{con.origin}: connection {con}: input '{b}.{bv}' is already driven "
                          f"by {driven[(b, bv)]}", component=b, variable=bv)
    driven[(b, bv)] = f"'{a}.{av}' ({con.origin})"
    links[b].append(Link(b, bv, a, av, con.origin, None if conv.identity else conv))


def _names(info):
    """The names a scenario may use of a model: its variables and its arrays."""
    return {**info.variables, **info.arrays}


def _shown(names):
    return ", ".join(names[:3]) + (f", ... ({len(names)} in all)" if len(names) > 3 else "")


def _why_unchecked(src, dst):
    """Why a connection's units cannot be compared (conversion() gave a warning)."""
    def side(word, u):
        if u is None:
            return f"the {word} declares no unit"
        if not u.defined:
            return f"the {word}'s unit {u.name!r} is defined nowhere"
        return None
    return " and ".join(x for x in (side("source", src), side("destination", dst)) if x)


def _apply_no_feedthrough(infos, patterns):
    """(infos with the outputs matching patterns declared to have no feedthrough, notes)."""
    patterns = list(patterns)
    if not patterns:
        return infos, []
    infos = dict(infos)
    notes = []
    for pat in patterns:
        comp_pat, dot, var_pat = pat.partition(".")
        hit = False
        for comp, info in list(infos.items()):
            if not fnmatch.fnmatchcase(comp, comp_pat):
                continue
            outs = [n for n, v in info.variables.items() if v.causality == "output"
                    and fnmatch.fnmatchcase(n, var_pat if dot else "*")]
            if outs:
                hit = True
                feed = dict(info.feedthrough)
                feed.update({n: set() for n in outs})
                infos[comp] = dataclasses.replace(info, feedthrough=feed,
                                                  undeclared=info.undeclared - set(outs))
                notes.append(f"{comp}: the scenario declares no feedthrough for {len(outs)} "
                             f"output(s) ({pat})")
        if not hit:
            raise MasterError(f"no_feedthrough: '{pat}' matches no output of any component "
                              f"(components: {', '.join(infos)})")
    return infos, notes


def vehicle_commands() -> tuple:
    """The force and torque groups of the vehicle table's vehicles (fltrack/ssp/vehicles.py)
    that DEFAULT_RECORDED does not name: recorded by default too, so every vehicle's run
    has its commands to plot."""
    from ..ssp.vehicles import VEHICLES
    groups = (g for v in VEHICLES.values() for g in (v.force, v.torque))
    return tuple(g for g in dict.fromkeys(groups) if g not in DEFAULT_RECORDED)


def default_record(system, infos: dict[str, ModelInfo], defaults: bool = True) -> list[str]:
    """The always-recorded positions (and, if defaults, the default diagnostics and every
    vehicle's commands) of every component that has them as Real outputs, as
    "component.variable" (an output of such a name of another type is not recorded unless
    the scenario asks for it: an automatic name never refuses a run)."""
    groups = ALWAYS_RECORDED + (DEFAULT_RECORDED + vehicle_commands() if defaults else ())
    out = []
    for comp in system.components:
        variables = infos[comp.name].variables
        for group in groups:
            out += [f"{comp.name}.{n}" for n, v in variables.items()
                    if v.causality == "output" and v.type == "Real"
                    and (n == group or n.startswith(group + "["))]
    return out


def feedthrough_order(names: list[str], links: dict, infos: dict[str, ModelInfo],
                      fetch: dict | None = None) -> tuple[list[str], list[list[str]]]:
    """(order, loops): the components in feedthrough order -- every component after the
    sources of the inputs its outputs depend on directly -- and the algebraic loops, the
    groups of components whose outputs depend on each other's directly (a strongly
    connected component of the feedthrough graph, or one component feeding itself through).
    A loop's members stand together in the order, in system order; between groups the order
    is topological with ties in system order.  With fetch ({component: outputs the master
    reads}), an output nobody reads (not connected, not recorded: e.g. the plant's applied
    thrust, docs/actuators.md) orders nothing."""
    pos = {n: i for i, n in enumerate(names)}
    deps = {n: set() for n in names}
    for comp in names:
        feeding = infos[comp].feeding_inputs(None if fetch is None else set(fetch[comp]))
        for link in links[comp]:
            if link.dst_var in feeding:
                deps[comp].add(link.src)
    groups = _strongly_connected(names, deps, pos)
    group_of = {n: k for k, g in enumerate(groups) for n in g}
    gdeps = {k: {group_of[d] for n in g for d in deps[n]} - {k} for k, g in enumerate(groups)}
    first = {k: min(pos[n] for n in g) for k, g in enumerate(groups)}
    # Kahn's algorithm, the ready group first in system order (a heap: linear-logarithmic)
    waiting = {k: len(d) for k, d in gdeps.items()}
    users = {k: [] for k in gdeps}
    for k, d in gdeps.items():
        for j in d:
            users[j].append(k)
    ready = [(first[k], k) for k, n in waiting.items() if n == 0]
    heapq.heapify(ready)
    order, loops = [], []
    while ready:
        _, k = heapq.heappop(ready)
        members = sorted(groups[k], key=pos.get)
        order += members
        if len(members) > 1 or members[0] in deps[members[0]]:
            loops.append(members)
        for j in users[k]:
            waiting[j] -= 1
            if waiting[j] == 0:
                heapq.heappush(ready, (first[j], j))
    return order, loops


def _strongly_connected(names, deps, pos):
    """Tarjan's strongly connected components of the graph n -> deps[n] (iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in names:
        if root in index:
            continue
        work = [(root, iter(sorted(deps[root], key=pos.get)))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(deps[nxt], key=pos.get))))
                elif nxt in on:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    m = stack.pop()
                    on.discard(m)
                    group.append(m)
                    if m == node:
                        break
                out.append(group)
    return out
