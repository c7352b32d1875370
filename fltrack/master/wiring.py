"""The wiring check: a system's components, connections, parameters and record list
checked against the models before anything is instantiated (names, causality, types,
units, inputs driven twice, parameter values), and the feedthrough order the masters
resolve the connections in (a cycle of direct feedthrough, an algebraic loop, is refused).
"""
import math
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import MasterError, suggest
from .model_info import ModelInfo

#: outputs recorded for every component that has them: vehicle, target and reference
#: positions (the interface contracts fix these names), then default diagnostics
ALWAYS_RECORDED = ("o_world", "target_pos", "ref_pos")
DEFAULT_RECORDED = ("y", "thrust", "torque_body", "Omega_body", "v_world", "orthonormality_error")


@dataclass
class Link:
    """One input of a component and the output that drives it."""
    dst: str
    dst_var: str
    src: str
    src_var: str
    origin: str


@dataclass
class Coupling:
    order: list                      # component names, feedthrough (Gauss-Seidel) order
    links: dict                      # component -> [Link] (its driven inputs)
    fetch: dict                      # component -> [output names fetched every step]
    record: list                     # [(component, variable)] in CSV column order
    parameters: dict                 # component -> {variable: Parameter}


def check_coupling(system, infos: dict[str, ModelInfo], parameters: dict,
                   record: Iterable[str] = ()) -> "Coupling":
    """Check the whole system against the models before anything is instantiated.

    system: SystemDef; infos: {component: ModelInfo}; parameters: {component: {var: Parameter}};
    record: iterable of "component.variable".  Returns a Coupling or raises MasterError.
    """
    names = [c.name for c in system.components]
    if not names:
        raise MasterError(f"{system.path}: the system has no components")
    for comp in system.components:
        info = infos[comp.name]
        for con in comp.connectors:
            v = info.variables.get(con.name)
            where = f"{comp.origin}: component '{comp.name}' connector '{con.name}'"
            if v is None:
                raise MasterError(f"{where}: the FMU has no variable '{con.name}'"
                                  f"{suggest(con.name, info.variables)}",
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
            if v is None:
                raise MasterError(f"{con.origin}: connection {con}: component '{elem}' has no "
                                  f"variable '{var}'{suggest(var, infos[elem].variables)}",
                                  component=elem, variable=var)
            ends.append((elem, var, v))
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
        if a_var.unit and b_var.unit and a_var.unit != b_var.unit:
            raise MasterError(f"{con.origin}: connection {con}: unit mismatch, '{a}.{av}' is in "
                              f"{a_var.unit} but '{b}.{bv}' in {b_var.unit} (no unit conversion)",
                              component=b, variable=bv)
        if (b, bv) in driven:
            raise MasterError(f"{con.origin}: connection {con}: input '{b}.{bv}' is already driven "
                              f"by {driven[(b, bv)]}", component=b, variable=bv)
        driven[(b, bv)] = f"'{a}.{av}' ({con.origin})"
        links[b].append(Link(b, bv, a, av, con.origin))
    # parameters: names, causality and types
    for comp, params in parameters.items():
        info = infos[comp]
        for var, p in params.items():
            v = info.variables.get(var)
            where = f"{p.origin or system.path}: parameter '{comp}.{var}'"
            if v is None:
                raise MasterError(f"{where}: component '{comp}' has no variable '{var}'"
                                  f"{suggest(var, info.variables)}", component=comp, variable=var)
            if v.causality not in ("parameter", "input") or v.variability == "constant":
                raise MasterError(f"{where}: the variable has causality '{v.causality}' and cannot "
                                  "be given a value", component=comp, variable=var)
            if (comp, var) in driven:
                raise MasterError(f"{where}: the input is driven by a connection from "
                                  f"{driven[(comp, var)]} and cannot also be given a value",
                                  component=comp, variable=var)
            ok = (p.type == v.type or (p.type == "Enumeration" and v.type == "Integer")
                  or (p.type == "Integer" and v.type == "Real")
                  or (p.type == "Real" and v.type == "Integer" and float(p.value).is_integer()))
            if not ok:
                raise MasterError(f"{where}: value of type {p.type} for a variable of type {v.type}",
                                  component=comp, variable=var)
            if v.type == "Real" and not math.isfinite(float(p.value)):
                raise MasterError(f"{where}: value {p.value!r} is not finite", component=comp,
                                  variable=var)
            if p.unit and v.unit and p.unit != v.unit:
                raise MasterError(f"{where}: value given in {p.unit} but the variable is in {v.unit}",
                                  component=comp, variable=var)
    # record list
    rec = []
    for full in record:
        comp, dot, var = full.partition(".")
        if not dot or comp not in infos:
            raise MasterError(f"record: '{full}' names no component{suggest(comp, infos)}; use "
                              "component.variable", component=comp)
        v = infos[comp].variables.get(var)
        if v is None:
            raise MasterError(f"record: component '{comp}' has no variable '{var}'"
                              f"{suggest(var, infos[comp].variables)}", component=comp,
                              variable=var)
        if v.type != "Real":
            raise MasterError(f"record: '{full}' is {v.type}; only Real variables are recorded",
                              component=comp, variable=var)
        if (comp, var) not in rec:
            rec.append((comp, var))
    order = feedthrough_order(names, links, infos)
    fetch = {n: [] for n in names}
    for comp in names:
        for link in links[comp]:
            if link.src_var not in fetch[link.src]:
                fetch[link.src].append(link.src_var)
    for comp, var in rec:
        if var not in fetch[comp]:
            fetch[comp].append(var)
    return Coupling(order, links, fetch, rec, parameters)


def default_record(system, infos: dict[str, ModelInfo], defaults: bool = True) -> list[str]:
    """The always-recorded positions (and, if defaults, the default diagnostics) of every
    component that has them, as "component.variable"."""
    groups = ALWAYS_RECORDED + (DEFAULT_RECORDED if defaults else ())
    out = []
    for comp in system.components:
        variables = infos[comp.name].variables
        for group in groups:
            out += [f"{comp.name}.{n}" for n, v in variables.items()
                    if v.causality == "output" and (n == group or n.startswith(group + "["))]
    return out


def feedthrough_order(names: list[str], links: dict, infos: dict[str, ModelInfo]) -> list[str]:
    """Topological order of the components under direct feedthrough (Kahn, ties in system
    order).  A cycle is an algebraic loop and is refused."""
    deps = {n: set() for n in names}
    for comp in names:
        feeding = infos[comp].feeding_inputs()
        for link in links[comp]:
            if link.dst_var in feeding and link.src != comp:
                deps[comp].add(link.src)
            elif link.dst_var in feeding and link.src == comp:
                raise MasterError(f"{link.origin}: algebraic loop: '{comp}.{link.src_var}' drives "
                                  f"'{comp}.{link.dst_var}', which it depends on directly",
                                  component=comp, variable=link.dst_var)
    order, done = [], set()
    while len(order) < len(names):
        ready = [n for n in names if n not in done and deps[n] <= done]
        if not ready:
            loop = [n for n in names if n not in done]
            raise MasterError("algebraic loop: the outputs of " + ", ".join(loop) + " depend "
                              "directly on each other's outputs (direct feedthrough in a cycle); "
                              "break the loop with a component without feedthrough")
        order.append(ready[0])
        done.add(ready[0])
    return order
