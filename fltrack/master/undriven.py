"""Inputs nothing drives (issue 23): an input that is neither connected nor given a value
holds its start value for the whole run, which is silent nonsense when the block needs it
(an SSD without its thrust connection ran "completed" with a thrust that never reached the
plant).  So, for a component whose system file names the block contract it implements
(the SSP annotation ``org.fltrack.contract``, :func:`fltrack.master.optional.contract_interface`):

* an input of the block's **core** contract (``Var.extension is None``) that is neither
  connected nor bound is an error, one line naming the component, the input and the
  contract: the core is what the paper's block needs, its reason to exist;
* an input of an optional extension is no fault where the block does not read it: it is
  read only under a setting the component does not have (``Var.read_when``: a formation's
  neighbour port of weight 0, the external reference's inputs with another reference kind),
  or, without such a setting, its extension is inert with the component's values
  (``Interface.inert``);

every other undriven input -- an optional one the block reads, one the contract does not
know, any input of a component without the annotation -- is a warning, on the console and
in summary.json ("undriven_inputs").  Called by ``wiring.check_coupling`` (so every master
and command that checks a system applies it).
"""
from .errors import MasterError
from .optional import contract_interface


def _value(iface, params, name):
    """The value of the component's parameter name: the one given, else the contract's
    start value."""
    p = params.get(name)
    return p.value if p is not None else iface.var(name).start


def _read(iface, params, var) -> bool:
    """False if the contract says the block does not read the input var with params: its
    read_when setting is not the component's, or (without one) its extension is inert."""
    if var.read_when is not None:
        name, wanted = var.read_when
        value = _value(iface, params, name)
        if wanted is None:
            return not iface.var(name).at_start(value)
        try:
            return float(value) == float(wanted)
        except (TypeError, ValueError):
            return True
    if var.extension is not None:
        ext_vars = iface.extension_variables(var.extension)
        return not iface.inert(var.extension, {v.name: params[v.name].value for v in ext_vars
                                               if v.name in params})
    return True


def undriven_inputs(system, infos, links, parameters) -> tuple[dict, list]:
    """({component: [input]} of the undriven inputs that warrant a warning, the warning
    lines); MasterError for an undriven core input (see the module docstring).

    links: {component: [Link]} (the driven inputs); parameters: {component: {variable:
    Parameter}} as given (before the values equal to the start values are dropped)."""
    found, lines = {}, []
    for comp in system.components:
        info = infos[comp.name]
        driven = {l.dst_var for l in links.get(comp.name, ())}
        params = parameters.get(comp.name, {})
        free = [n for n, v in info.variables.items()
                if v.causality == "input" and n not in driven and n not in params]
        if not free:
            continue
        iface = contract_interface(comp)
        if iface is not None:
            core = [n for n in free if n in iface.index and iface.var(n).extension is None]
            if core:
                more = f" (and {len(core) - 1} more core input(s))" if len(core) > 1 else ""
                raise MasterError(
                    f"{comp.origin or system.path}: component '{comp.name}': input "
                    f"'{core[0]}'{more} of the {comp.contract[0]} contract's core is neither "
                    "connected nor given a value: the block needs it (add its ssd:Connection, "
                    "or bind a value in a parameter set)", component=comp.name,
                    variable=core[0])
            free = [n for n in free if n not in iface.index or _read(iface, params, iface.var(n))]
        if free:
            found[comp.name] = free
            shown = ", ".join(free[:6]) + (f", ... ({len(free)} in all)" if len(free) > 6 else "")
            lines.append(f"{comp.name}: {len(free)} input(s) neither connected nor given a "
                         f"value, held at their start values: {shown}")
    return found, lines
