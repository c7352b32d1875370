"""The co-simulation master: loads the FMI 2.0 CS FMUs named in an SSP system, checks the
wiring, steps them with a fixed communication step and records results to CSV.

Algorithms (``algorithm=``):

* ``gauss-seidel`` (default): the components step one after the other in the order of the
  feedthrough graph (a component whose outputs depend algebraically on an input comes after
  the source of that input).  Each component's inputs are set just before it steps, from the
  latest outputs: components earlier in the order have already reached t + h.
* ``jacobi``: all components step from t to t + h with inputs from time t; then the
  outputs at t + h are exchanged in feedthrough order.

Either way the exchange at a communication point resolves direct feedthrough in that order,
so every input seen at t is consistent with the outputs at t.  Per step each component gets
exactly one batched fmi2SetReal, one fmi2DoStep and one fmi2GetReal, with value references
resolved once into preallocated ctypes arrays.

Errors: every problem found before stepping (unknown component or variable, wrong causality
or type, unit mismatch, input driven twice, algebraic loop, bad parameter name or type, bad
experiment) raises :class:`MasterError` naming the file, line, component and variable.  An
FMU error while running stops the run: the error names the component, the FMI function, the
time and the FMU's own log messages, and the results recorded so far are written.
"""
import csv
import ctypes
import difflib
import math
import time as _time
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path

from .ssp import SspError, component_parameters, read_system

#: outputs recorded for every component that has them: vehicle, target and reference
#: positions (the interface contracts fix these names), then default diagnostics
ALWAYS_RECORDED = ("o_world", "target_pos", "ref_pos")
DEFAULT_RECORDED = ("y", "thrust", "torque_body", "Omega_body", "v_world", "orthonormality_error")

ALGORITHMS = {"gs": "gauss-seidel", "gauss-seidel": "gauss-seidel", "jacobi": "jacobi"}
FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 1, 2, 3, 4
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class MasterError(RuntimeError):
    """A co-simulation that cannot start or cannot go on."""

    def __init__(self, message, component=None, variable=None, time=None, log=()):
        self.component = component
        self.variable = variable
        self.time = time
        self.log = list(log)
        if self.log:
            message += "\n  FMU log:\n" + "\n".join(f"    [{s}] {m}" for s, m in self.log)
        super().__init__(message)


# ------------------------------------------------------------------ model information
@dataclass
class ModelVar:
    name: str
    vr: int
    causality: str
    type: str
    unit: str = ""
    variability: str = ""
    start: object = None


@dataclass
class ModelInfo:
    """What the master needs to know of one model: its variables and which inputs each
    output depends on directly (None: not declared, assume all)."""
    model_name: str
    variables: dict
    feedthrough: dict = field(default_factory=dict)
    fmi_version: str = "2.0"
    guid: str = ""
    model_identifier: str = ""
    can_cs: bool = True
    can_me: bool = False
    me_model_identifier: str = ""
    n_states: int = 0
    n_event_indicators: int = 0

    def depends(self, output):
        deps = self.feedthrough.get(output)
        if deps is None:
            return {n for n, v in self.variables.items() if v.causality == "input"}
        return deps


def model_info_from_fmu(path):
    """ModelInfo from an FMU's modelDescription.xml (via fmpy)."""
    from fmpy import read_model_description
    path = Path(path)
    if not path.is_file():
        raise MasterError(f"FMU {path} not found")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise MasterError(f"FMU {path} cannot be read (corrupt or not an FMU): {exc}") from None
    variables = {}
    for v in md.modelVariables:
        if getattr(v, "dimensions", None):
            continue  # FMI 3 arrays: not connectable here (the contracts use scalars)
        variables[v.name] = ModelVar(v.name, v.valueReference, v.causality,
                                     _TYPE_NAMES.get(v.type, v.type),
                                     v.unit or (v.declaredType.unit if v.declaredType else "") or "",
                                     v.variability, v.start)
    feed = {}
    for u in md.outputs:
        feed[u.variable.name] = (None if u.dependencies is None
                                 else {d.name for d in u.dependencies if d.causality == "input"})
    cs, me = md.coSimulation, md.modelExchange
    return ModelInfo(md.modelName, variables, feed, md.fmiVersion, md.guid,
                     cs.modelIdentifier if cs else "", cs is not None, me is not None,
                     me.modelIdentifier if me else "", len(md.derivatives),
                     int(md.numberOfEventIndicators or 0))


#: FMI 3 type names as the checks (written for FMI 2 and SSP) know them
_TYPE_NAMES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer",
               "Int16": "Integer", "Int8": "Integer", "UInt32": "Integer", "UInt64": "Integer",
               "UInt16": "Integer", "UInt8": "Integer"}


def model_info_from_interface(iface):
    variables = {v.name: ModelVar(v.name, i, v.causality, v.type, v.unit,
                                  "fixed" if v.causality == "parameter" else "continuous", v.start)
                 for i, v in enumerate(iface.variables)}
    feed = {n: set(iface.var(n).feedthrough) for n in iface.outputs}
    return ModelInfo(iface.model_name, variables, feed)


# ------------------------------------------------------------------ checked wiring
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


def _suggest(name, options):
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def check_coupling(system, infos, parameters, record=()):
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
                                  f"{_suggest(con.name, info.variables)}",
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
                                  f"{_suggest(elem, infos)}", component=elem)
            v = infos[elem].variables.get(var)
            if v is None:
                raise MasterError(f"{con.origin}: connection {con}: component '{elem}' has no "
                                  f"variable '{var}'{_suggest(var, infos[elem].variables)}",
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
                                  f"{_suggest(var, info.variables)}", component=comp, variable=var)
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
            raise MasterError(f"record: '{full}' names no component{_suggest(comp, infos)}; use "
                              "component.variable", component=comp)
        v = infos[comp].variables.get(var)
        if v is None:
            raise MasterError(f"record: component '{comp}' has no variable '{var}'"
                              f"{_suggest(var, infos[comp].variables)}", component=comp,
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


def default_record(system, infos, defaults=True):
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


def feedthrough_order(names, links, infos):
    """Topological order of the components under direct feedthrough (Kahn, ties in system
    order).  A cycle is an algebraic loop and is refused."""
    deps = {n: set() for n in names}
    for comp in names:
        info = infos[comp]
        feeding = set()
        for out in (n for n, v in info.variables.items() if v.causality == "output"):
            feeding |= info.depends(out)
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


# ------------------------------------------------------------------ instances
class FmuInstance:
    """One FMI 2.0 CS instance, with batched get/set on preallocated arrays."""

    def __init__(self, name, path, info, unzipdir, logger):
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.path = path
        self.info = info
        self._logger = logger
        try:
            self.fmu = FMU2Slave(guid=info.guid, unzipDirectory=unzipdir,
                                 modelIdentifier=info.model_identifier, instanceName=name)
        except Exception as exc:
            raise MasterError(f"component '{name}': cannot load {path}: {exc}", component=name) from None
        self._raw = self.fmu._functions
        self.component = None

    def _check(self, status, fname, t=None, variable=None):
        if status > FMI_WARNING:
            when = "" if t is None else f" at t = {t:.6g} s"
            raise MasterError(f"component '{self.name}' ({Path(self.path).name}): {fname} returned "
                              f"{_STATUS[status]}{when}", component=self.name, variable=variable,
                              time=t, log=self._logger.messages(self.name))

    def instantiate(self):
        from fmpy.fmi2 import fmi2CoSimulation
        f = self._raw["fmi2Instantiate"]
        uri = Path(self.fmu.unzipDirectory, "resources").as_uri()
        self._logger.ensure()
        self.component = f(self.name.encode(), fmi2CoSimulation, self.info.guid.encode(),
                           uri.encode(), ctypes.byref(self._logger.callbacks), 0, 1)
        if not self.component:
            raise MasterError(f"component '{self.name}': fmi2Instantiate of {self.path} failed",
                              component=self.name, log=self._logger.messages(self.name))
        self.fmu.component = self.component

    def setup(self, start, stop):
        st = self._raw["fmi2SetupExperiment"](self.component, 0, 0.0, start, 1, stop)
        self._check(st, "fmi2SetupExperiment", start)

    def set_parameters(self, params):
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference
        for var, p in params.items():
            v = self.info.variables[var]
            vr = (fmi2ValueReference * 1)(v.vr)
            if v.type == "Real":
                st = self._raw["fmi2SetReal"](self.component, vr, 1, (fmi2Real * 1)(float(p.value)))
                fname = "fmi2SetReal"
            elif v.type in ("Integer", "Enumeration"):
                st = self._raw["fmi2SetInteger"](self.component, vr, 1, (fmi2Integer * 1)(int(p.value)))
                fname = "fmi2SetInteger"
            elif v.type == "Boolean":
                st = self._raw["fmi2SetBoolean"](self.component, vr, 1, (fmi2Boolean * 1)(int(bool(p.value))))
                fname = "fmi2SetBoolean"
            else:
                raise MasterError(f"parameter '{self.name}.{var}': type {v.type} is not supported",
                                  component=self.name, variable=var)
            self._check(st, f"{fname}('{var}')", variable=var)

    def enter_init(self):
        self._check(self._raw["fmi2EnterInitializationMode"](self.component),
                    "fmi2EnterInitializationMode")

    def exit_init(self):
        self._check(self._raw["fmi2ExitInitializationMode"](self.component),
                    "fmi2ExitInitializationMode")

    def configure(self, inputs, outputs):
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference
        v = self.info.variables
        self._n_in, self._n_out = len(inputs), len(outputs)
        self._in_vr = (fmi2ValueReference * len(inputs))(*[v[n].vr for n in inputs])
        self._in_val = (fmi2Real * len(inputs))()
        self._out_vr = (fmi2ValueReference * len(outputs))(*[v[n].vr for n in outputs])
        self._out_val = (fmi2Real * len(outputs))()
        self._set = self._raw["fmi2SetReal"]
        self._get = self._raw["fmi2GetReal"]
        self._step = self._raw["fmi2DoStep"]
        self._inputs = inputs

    def set_inputs(self, values, t):
        if self._n_in:
            self._in_val[:] = values
            st = self._set(self.component, self._in_vr, self._n_in, self._in_val)
            if st > FMI_WARNING:
                self._check(st, "fmi2SetReal", t)

    def get_outputs(self, t):
        if not self._n_out:
            return []
        st = self._get(self.component, self._out_vr, self._n_out, self._out_val)
        if st > FMI_WARNING:
            self._check(st, "fmi2GetReal", t)
        return self._out_val  # reused buffer: read before the next get of this instance

    def do_step(self, t, h):
        st = self._step(self.component, t, h, 1)
        if st > FMI_WARNING:
            self._check(st, "fmi2DoStep", t)

    def save_state(self):
        try:
            return self.fmu.getFMUstate()
        except Exception as exc:
            raise MasterError(f"component '{self.name}': fmi2GetFMUstate failed ({exc}); the "
                              "adaptive step needs FMUs that can save their state",
                              component=self.name, log=self._logger.messages(self.name)) from None

    def restore_state(self, state):
        self.fmu.setFMUstate(state)

    def free_state(self, state):
        self.fmu.freeFMUstate(state)

    def close(self):
        if self.component:
            try:
                self._raw["fmi2Terminate"](self.component)
            finally:
                self._raw["fmi2FreeInstance"](self.component)
                self.component = None
        try:
            self.fmu.freeLibrary()
        except Exception:
            pass


class CoreInstance:
    """The same protocol around a model core in this process (no FMI): the direct loop."""

    def __init__(self, name, core_class, info):
        self.name = name
        self.core_class = core_class
        self.info = info
        iface = core_class.interface
        self._iface = iface
        self._params = {n: iface.var(n).start for n in iface.parameters}
        self._u = [iface.var(n).start for n in iface.inputs]
        self._feedthrough = iface.has_feedthrough

    def instantiate(self):
        pass

    def setup(self, start, stop):
        self._t = start

    def set_parameters(self, params):
        for var, p in params.items():
            if var in self._params:
                self._params[var] = p.value
            else:
                self._u[self._iface.inputs.index(var)] = float(p.value)

    def enter_init(self):
        self._build()

    def _build(self):
        from .contract import ParameterError
        try:
            self.core = self.core_class(self._params)
        except ParameterError as exc:
            raise MasterError(f"component '{self.name}': {exc}", component=self.name,
                              variable=exc.name) from None
        self.x = self.core.initial_state()
        self._y = None

    def exit_init(self):
        pass

    def configure(self, inputs, outputs):
        pos = {n: i for i, n in enumerate(self._iface.inputs)}
        self._in_pos = [pos[n] for n in inputs]
        outs = {n: i for i, n in enumerate(self._iface.outputs)}
        self._out_pos = [outs.get(n) for n in outputs]
        self._out_names = list(outputs)
        self._only_outputs = None not in self._out_pos
        self._getter = (itemgetter(*self._out_pos) if self._only_outputs and len(outputs) > 1
                        else None)

    def set_inputs(self, values, t):
        u = self._u
        s = sum(values)
        if s - s != 0.0:
            for i, val in zip(self._in_pos, values):
                if not math.isfinite(val):
                    name = self._iface.inputs[i]
                    raise MasterError(f"component '{self.name}': input '{name}' = {val!r} is not "
                                      f"finite at t = {t:.6g} s", component=self.name,
                                      variable=name, time=t)
        for i, val in zip(self._in_pos, values):
            u[i] = val
        if self._feedthrough:
            self._y = None

    def get_outputs(self, t):
        from .contract import ModelError
        if self._y is None:
            try:
                self._y = self.core.outputs(self._t, self.x, self._u)
            except ModelError as exc:
                raise MasterError(f"component '{self.name}': {exc}", component=self.name,
                                  time=self._t) from None
        y = self._y
        if self._getter is not None:
            return self._getter(y)
        if self._only_outputs:
            return [y[i] for i in self._out_pos]
        # inputs or parameters being recorded
        return [y[i] if i is not None else float(self._params[n] if n in self._params
                                                  else self._u[self._iface.inputs.index(n)])
                for i, n in zip(self._out_pos, self._out_names)]

    def do_step(self, t, h):
        from .contract import ModelError
        try:
            self.x = self.core.step(t, h, self.x, self._u)
        except ModelError as exc:
            raise MasterError(f"component '{self.name}': {exc}", component=self.name, time=t) from None
        except Exception as exc:
            raise MasterError(f"component '{self.name}': internal error in the step from t = {t:.6g} "
                              f"s: {type(exc).__name__}: {exc}", component=self.name, time=t) from None
        self._t = t + h
        self._y = None

    def save_state(self):
        return (list(self.x), self._t, list(self._u))

    def restore_state(self, state):
        self.x, self._t, u = list(state[0]), state[1], state[2]
        self._u[:] = u
        self._y = None

    def free_state(self, state):
        pass

    def close(self):
        pass


def _runs(pairs):
    """[(component, position)] -> [(component, start, stop)] contiguous runs, so inputs are
    gathered by slicing."""
    runs = []
    for a, b in pairs:
        if runs and runs[-1][0] == a and runs[-1][2] == b:
            runs[-1][2] = b + 1
        else:
            runs.append([a, b, b + 1])
    return [tuple(r) for r in runs]


def _gather(outs, runs):
    values = []
    for a, b, e in runs:
        values += outs[a][b:e]
    return values


class _LogDispatch:
    """The one FMI logger of the process, dispatching to the _Logger of each instance.

    FMI 2 loggers are variadic (printf-style); fmpy formats messages through a small C
    proxy (``fmpy.logging.addLoggerProxy``) that keeps a *single* global Python callback,
    the one registered last.  Registering one callback per logger, as fltrack once did,
    sends every instance's messages to the newest logger and, once that logger is garbage
    collected, makes the next message call freed memory (a segfault, seen in a test that
    audited an FMU after a co-simulation had ended).  So the callback registered with the
    proxy is this permanent dispatcher; each _Logger passes its own id as the FMI
    componentEnvironment, which the FMU hands back with every message.  Messages from
    instances created with fmpy's default callbacks (no environment) are printed as fmpy
    prints them.  ``ensure()`` re-registers the dispatcher (cheap), in case other code
    registered a logger of its own since; it is called before every instantiation and at
    the start of every run.  Code that registers loggers with the proxy from other threads
    while a co-simulation runs can still redirect its messages (fmpy's limitation)."""

    def __init__(self):
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free
        import weakref
        self.loggers = weakref.WeakValueDictionary()
        self._ids = iter(range(1, 2 ** 62))
        self._types = (fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE(calloc), fmi2CallbackFreeMemoryTYPE(free))
        self.thunk = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.allocateMemory, self.callbacks.freeMemory = self._types[2:]
        try:
            from fmpy.logging import addLoggerProxy
        except Exception:  # pragma: no cover - no proxy: messages arrive unformatted
            addLoggerProxy = None
        self._add = addLoggerProxy
        self.ensure()

    def ensure(self):
        self.callbacks.logger = self.thunk
        if self._add is not None:
            self._add(ctypes.byref(self.callbacks))  # callbacks.logger is now the proxy

    def _log(self, env, instance, status, category, message):
        logger = self.loggers.get(env) if env else None
        if logger is not None:
            logger.record(instance, status, message)
        else:  # fmpy's default callbacks: print, as fmpy.fmi1.printLogMessage does
            label = _STATUS[status].upper() if 0 <= status < len(_STATUS) else str(status)
            print(f"[{label}] {message.decode(errors='replace') if message else ''}")

    def register(self, logger):
        """fmi2CallbackFunctions for one _Logger: the proxy, and its id as environment."""
        key = next(self._ids)
        self.loggers[key] = logger
        cb = self._types[0]()
        cb.logger = self.callbacks.logger
        cb.allocateMemory, cb.freeMemory = self._types[2:]
        cb.componentEnvironment = key
        return cb


_DISPATCH = None


def _dispatch():
    global _DISPATCH
    if _DISPATCH is None:
        _DISPATCH = _LogDispatch()
    return _DISPATCH


class _Logger:
    """FMI logger callback collecting messages per instance."""

    def __init__(self, echo=False):
        self._messages = {}
        self.errors = 0
        self.echo = echo
        self.callbacks = _dispatch().register(self)

    @staticmethod
    def ensure():
        _dispatch().ensure()

    def record(self, instance, status, message):
        name = instance.decode(errors="replace") if instance else ""
        text = message.decode(errors="replace") if message else ""
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self._messages.setdefault(name, []).append((label, text))
        if status >= FMI_ERROR:
            self.errors += 1
        if self.echo:
            print(f"[{name}] {label}: {text}")

    def mark(self):
        return (self.errors, {k: len(v) for k, v in self._messages.items()})

    def rollback(self, mark):
        """Forget the messages logged since mark (a rolled-back trial step)."""
        self.errors = mark[0]
        for k in list(self._messages):
            self._messages[k] = self._messages[k][:mark[1].get(k, 0)]

    def check_since(self, mark):
        if self.errors != mark[0]:
            for name, msgs in self._messages.items():
                new = msgs[mark[1].get(name, 0):]
                errs = [(s, m) for s, m in new if s in ("error", "fatal")]
                if errs:
                    raise MasterError(f"component '{name}' reported an error", component=name,
                                      log=errs)

    def errors_of(self, name):
        return sum(1 for s, _ in self._messages.get(name, ()) if s in ("error", "fatal"))

    def messages(self, name, min_status="warning"):
        rank = {s: i for i, s in enumerate(_STATUS)}
        return [(s, m) for s, m in self._messages.get(name, []) if rank.get(s, 9) >= rank[min_status]]


# ------------------------------------------------------------------ experiment
@dataclass
class Experiment:
    """start, stop, communication step, output interval, algorithm; with adaptive=True the
    step is only the first one and adapts (step doubling) to keep the local coupling error
    of every connected signal below tolerance (absolute and relative), between step_min and
    step_max (default: the output interval), the output times always hit exactly."""
    start: float = 0.0
    stop: float = 1.0
    step: float = 0.01
    output_interval: float = None
    algorithm: str = "gauss-seidel"
    adaptive: bool = False
    tolerance: float = 1e-3
    step_min: float = 1e-5
    step_max: float = None

    def check(self):
        for name in ("start", "stop", "step"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MasterError(f"experiment: {name} = {v!r} is not a finite number")
        if not self.step > 0.0:
            raise MasterError(f"experiment: communication step must be > 0 s, got {self.step!r}")
        if not self.stop > self.start:
            raise MasterError(f"experiment: stop time {self.stop!r} must be after start time "
                              f"{self.start!r}")
        if self.adaptive:
            return self._check_adaptive()
        n = (self.stop - self.start) / self.step
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise MasterError(f"experiment: stop - start = {self.stop - self.start!r} s is not a "
                              f"multiple of the step {self.step!r} s")
        oi = self.output_interval if self.output_interval is not None else self.step
        if not (isinstance(oi, (int, float)) and oi > 0.0):
            raise MasterError(f"experiment: output interval must be > 0 s, got {oi!r}")
        k = oi / self.step
        if abs(k - round(k)) > 1e-6 * max(1.0, k) or round(k) < 1:
            raise MasterError(f"experiment: output interval {oi!r} s is not a multiple of the "
                              f"step {self.step!r} s")
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"experiment: unknown algorithm {self.algorithm!r}; choose "
                              "gauss-seidel (gs) or jacobi")
        return int(round(n)), int(round(k))

    def _check_adaptive(self):
        oi = self.output_interval
        if not (isinstance(oi, (int, float)) and oi > 0.0):
            raise MasterError("experiment: an adaptive step needs an output interval > 0 s")
        n = (self.stop - self.start) / oi
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise MasterError(f"experiment: stop - start is not a multiple of the output "
                              f"interval {oi!r} s")
        if not self.tolerance > 0.0:
            raise MasterError(f"experiment: tolerance must be > 0, got {self.tolerance!r}")
        hmax = self.step_max if self.step_max is not None else oi
        if not 0.0 < self.step_min <= self.step <= hmax:
            raise MasterError(f"experiment: need 0 < step_min ({self.step_min!r}) <= step "
                              f"({self.step!r}) <= step_max ({hmax!r})")
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"experiment: unknown algorithm {self.algorithm!r}")
        return int(round(n)), 1


@dataclass
class Result:
    csv_path: Path
    columns: list
    rows: int
    time: float            # last time written
    completed: bool
    wall_time: float
    load_time: float
    steps: int
    error: MasterError = None
    stats: dict = None


def read_with_parameters(system, parameter_sets=()):
    """(SystemDef, {component: {variable: Parameter}}) of a system file or SystemDef and
    extra parameter sets, SSP errors as MasterError."""
    try:
        sysdef = system if not isinstance(system, (str, Path)) else read_system(system)
        return sysdef, component_parameters(sysdef, parameter_sets)
    except SspError as exc:
        raise MasterError(str(exc)) from None


def unpack(system):
    """{FMU path: unpacked folder} of a system's components (each FMU once)."""
    from fmpy import extract
    unzipped = {}
    for comp in system.components:
        if comp.path not in unzipped:
            try:
                unzipped[comp.path] = extract(str(comp.path))
            except Exception as exc:
                raise MasterError(f"component '{comp.name}': cannot unpack {comp.path}: {exc}",
                                  component=comp.name) from None
    return unzipped


class Progress:
    """Throttles a progress callback progress(t, stop, wall seconds): at most once a second
    while running (report(t)), and once at the end (report.done(t))."""

    def __init__(self, callback, stop):
        self.callback, self.stop = callback, stop
        self.wall0 = _time.perf_counter()
        self.next = self.wall0 + 1.0

    def __call__(self, t):
        if self.callback is not None:
            now = _time.perf_counter()
            if now >= self.next:
                self.next = now + 1.0
                self.callback(t, self.stop, now - self.wall0)

    def done(self, t):
        if self.callback is not None:
            self.callback(t, self.stop, _time.perf_counter() - self.wall0)


class CoSimulation:
    """A checked, loaded system ready to run.

    system: path of an .ssd/.ssp/folder, or a SystemDef.
    parameter_sets: extra {"component.variable": Parameter} dicts applied after the SSD's own
    bindings (e.g. the scenario's .ssv files and command-line overrides).
    instances: "fmu" (default) or "core" to loop the model cores in this process instead.
    """

    def __init__(self, system, parameter_sets=(), record=(), instances="fmu", echo_log=False,
                 record_defaults=True):
        t0 = _time.perf_counter()
        self.system, params = read_with_parameters(system, parameter_sets)
        self.logger = _Logger(echo_log)
        self.instances = {}
        self.infos = {}
        self.kind = instances
        if instances not in ("fmu", "core"):
            raise MasterError(f"instances must be 'fmu' or 'core', not {instances!r}")
        if instances == "fmu":
            for comp in self.system.components:
                try:
                    self.infos[comp.name] = model_info_from_fmu(comp.path)
                except MasterError as exc:
                    raise MasterError(f"{comp.origin}: component '{comp.name}': {exc}",
                                      component=comp.name) from None
        if instances == "core":
            from .cores import core_for
            for comp in self.system.components:
                self.infos[comp.name] = model_info_from_interface(core_for(comp.path).interface)
        for name, info in self.infos.items():
            if info.fmi_version != "2.0" or not info.can_cs:
                raise MasterError(f"component '{name}': {self.system.component(name).path} is not an "
                                  "FMI 2.0 Co-Simulation FMU", component=name)
        record = default_record(self.system, self.infos, record_defaults) + list(record)
        self.coupling = check_coupling(self.system, self.infos, params, record)
        self.load_time = _time.perf_counter() - t0
        self._loaded = False

    def _load(self):
        t0 = _time.perf_counter()
        unzipped = unpack(self.system) if self.kind == "fmu" else {}
        for comp in self.system.components:
            info = self.infos[comp.name]
            if self.kind == "fmu":
                inst = FmuInstance(comp.name, comp.path, info, unzipped[comp.path], self.logger)
            else:
                from .cores import core_for
                inst = CoreInstance(comp.name, core_for(comp.path), info)
            self.instances[comp.name] = inst
        self._unzipped = list(unzipped.values())
        self.load_time += _time.perf_counter() - t0
        self._loaded = True

    def run(self, experiment, csv_path, progress=None):
        """Run the experiment and write the CSV; returns a Result.  On an FMU error the
        partial results are written and the Result carries the MasterError (re-raised by the
        caller if wanted: see :func:`run_system`)."""
        n_steps, every = experiment.check()
        algorithm = ALGORITHMS[experiment.algorithm]
        cp = self.coupling
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        columns = ["time"] + [f"{c}.{v}" for c, v in cp.record]
        rec_pos = [(c, cp.fetch[c].index(v)) for c, v in cp.record]
        rows = 0
        t = experiment.start
        last_written = None
        error = None
        self._rows, self._last_written, self._steps_done = 0, None, 0
        self._stats = None
        wall0 = _time.perf_counter()
        with open(csv_path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            try:
                if not self._loaded:
                    self._load()
                self.logger.ensure()
                wall0 = _time.perf_counter()
                t, rows, last_written = self._simulate(experiment, algorithm, n_steps, every,
                                                       writer, rec_pos, progress)
            except MasterError as exc:
                error = exc
                rows = self._rows
                last_written = self._last_written
            finally:
                fh.flush()
                self._close()
        wall = _time.perf_counter() - wall0
        return Result(csv_path, columns, rows, last_written, error is None, wall, self.load_time,
                      self._steps_done, error, getattr(self, "_stats", None))

    def _simulate(self, ex, algorithm, n_steps, every, writer, rec_pos, progress):
        cp = self.coupling
        order = cp.order
        inst = [self.instances[n] for n in order]
        idx = {n: i for i, n in enumerate(order)}
        # per component: sources of its inputs as (component index, position in its outputs);
        # "early" inputs feed through to an output and come from components earlier in the
        # order, "late" ones do not and may come from anywhere
        sources, early, late = [], [], []
        for n in order:
            feeding = set()
            info = self.infos[n]
            for out, v in info.variables.items():
                if v.causality == "output":
                    feeding |= info.depends(out)
            src = [(idx[l.src], cp.fetch[l.src].index(l.src_var)) for l in cp.links[n]]
            sources.append(_runs(src))
            e = [k for k, l in enumerate(cp.links[n]) if l.dst_var in feeding]
            early.append(bool(e))
            late.append(len(e) < len(src))
            if not src:
                sources[-1] = None
            if e and len(e) < len(src):
                raise MasterError(f"component '{n}': some inputs feed through and some do not; "
                                  "mixed components are not supported yet", component=n)
        self._rows, self._last_written, self._steps_done = 0, None, 0
        t0, h = ex.start, ex.step
        for n, c in zip(order, inst):
            c.instantiate()
        for n, c in zip(order, inst):
            c.setup(t0, ex.stop)
            c.set_parameters(cp.parameters.get(n, {}))
            c.configure([l.dst_var for l in cp.links[n]], cp.fetch[n])
        self._check_log("setting parameters", t0)
        for c in inst:
            c.enter_init()
        outs = [None] * len(inst)
        ncomp = len(inst)

        def exchange(t):
            """Make all outputs consistent at t: feedthrough inputs first, in order."""
            for i in range(ncomp):
                if early[i]:
                    inst[i].set_inputs(_gather(outs, sources[i]), t)
                outs[i] = inst[i].get_outputs(t)
            for i in range(ncomp):
                if late[i]:
                    inst[i].set_inputs(_gather(outs, sources[i]), t)

        exchange(t0)
        for c in inst:
            c.exit_init()
        self._check_log("initialization", t0)
        exchange(t0)
        self._check_log("initialization", t0)
        pos = {n: i for i, n in enumerate(order)}
        rec = [(pos[c], p) for c, p in rec_pos]

        def write(t):
            writer.writerow([t] + [outs[a][b] for a, b in rec])  # csv writes repr(float)
            self._rows += 1
            self._last_written = t

        write(t0)

        def advance(t, h):
            """One communication step of every component, from t to t + h."""
            if algorithm == "gauss-seidel":
                for i in range(ncomp):
                    c = inst[i]
                    src = sources[i]
                    if src is not None:
                        if len(src) == 1:
                            a, b, e = src[0]
                            c.set_inputs(outs[a][b:e], t)
                        else:
                            c.set_inputs(_gather(outs, src), t)
                    c.do_step(t, h)
                    outs[i] = c.get_outputs(t + h)
            else:
                for c in inst:
                    c.do_step(t, h)
                exchange(t + h)

        if ex.adaptive:
            return self._adaptive_loop(ex, inst, outs, advance, exchange, write, progress)
        logger = self.logger
        errors0 = logger.errors
        report = Progress(progress, ex.stop)
        t = t0
        for k in range(1, n_steps + 1):
            advance(t, h)
            t = t0 + k * h
            self._steps_done = k
            if logger.errors != errors0:
                self._check_log("stepping", t)
            if k % every == 0:
                write(t)
                report(t)
        report.done(t)
        return t, self._rows, self._last_written

    def _adaptive_loop(self, ex, inst, outs, advance, exchange, write, progress):
        """Step doubling with rollback through FMU states.  From the saved state at t, one
        step of H and two of H/2 are compared on every connected output; the local error of
        the zero-order-hold coupling is O(H^2), so the two-half-steps result is kept when
        max |y_2 - y_1| / (tol + tol |y_2|) <= 1 and the next H is scaled by
        0.9 (1/err)^(1/2) (at most 2x, at least 0.2x).  A rejected or failed trial (an FMU
        error, e.g. a diverging flip) restores the state and halves; below step_min the
        error stands."""
        cp = self.coupling
        order = cp.order
        checked = []  # per component: positions of its connected outputs in its fetch list
        for n in order:
            used = {l.src_var for links in cp.links.values() for l in links if l.src == n}
            checked.append([k for k, v in enumerate(cp.fetch[n]) if v in used])
        tol = ex.tolerance
        hmax = ex.step_max if ex.step_max is not None else ex.output_interval
        oi = ex.output_interval
        t, H = ex.start, ex.step
        n_out = 1
        stats = {"accepted": 0, "rejected": 0, "failed": 0, "h_min_used": math.inf,
                 "h_max_used": 0.0, "steps": []}
        self._stats = stats
        logger = self.logger
        report = Progress(progress, ex.stop)

        def snapshot():
            return [[outs[i][k] for k in checked[i]] for i in range(len(inst))]

        while t < ex.stop - 1e-12 * max(1.0, abs(ex.stop)):
            t_out = ex.start + n_out * oi
            h = min(H, t_out - t)
            states = [c.save_state() for c in inst]
            mark = logger.mark()
            try:
                try:
                    advance(t, h)
                    logger.check_since(mark)
                    y1 = snapshot()
                    for c, st in zip(inst, states):
                        c.restore_state(st)
                    exchange(t)
                    advance(t, 0.5 * h)
                    advance(t + 0.5 * h, 0.5 * h)
                    logger.check_since(mark)
                    y2 = snapshot()
                    err = 0.0
                    for a, b in zip(y1, y2):
                        for u, v in zip(a, b):
                            e = abs(v - u) / (tol + tol * abs(v))
                            if e > err:
                                err = e
                    failed = False
                except MasterError:
                    if h <= ex.step_min * (1 + 1e-9):
                        raise
                    failed, err = True, math.inf
                if err <= 1.0 or (h <= ex.step_min * (1 + 1e-9) and not failed):
                    t = t_out if abs(t + h - t_out) <= 1e-12 * max(1.0, abs(t_out)) else t + h
                    stats["accepted"] += 1
                    stats["h_min_used"] = min(stats["h_min_used"], h)
                    stats["h_max_used"] = max(stats["h_max_used"], h)
                    stats["steps"].append((t, h))
                    self._steps_done += 1
                    if t == t_out:
                        write(t)
                        n_out += 1
                    grow = 2.0 if err == 0.0 else min(2.0, max(0.2, 0.9 / math.sqrt(err)))
                    if h == H or grow < 1.0:
                        H = min(hmax, max(ex.step_min, h * grow))
                else:
                    stats["failed" if failed else "rejected"] += 1
                    logger.rollback(mark)
                    for c, st in zip(inst, states):
                        c.restore_state(st)
                    exchange(t)
                    H = max(ex.step_min, h * (0.5 if failed else max(0.2, 0.9 / math.sqrt(err))))
            finally:
                for c, st in zip(inst, states):
                    c.free_state(st)
            report(t)
        report.done(t)
        return t, self._rows, self._last_written

    def _check_log(self, phase, t):
        for name, inst in self.instances.items():
            errs = self.logger.messages(name, "error")
            if errs:
                raise MasterError(f"component '{name}' reported an error during {phase} "
                                  f"(t = {t:.6g} s)", component=name, time=t,
                                  log=self.logger.messages(name))

    def _close(self):
        for inst in self.instances.values():
            try:
                inst.close()
            except Exception:
                pass
        self.instances = {}
        self._loaded = False


def run_system(system, experiment, csv_path, parameter_sets=(), record=(), instances="fmu",
               progress=None, raise_on_error=True):
    """Load, check and run a system; returns the Result (raises MasterError on failure
    after writing the partial results, unless raise_on_error is False)."""
    sim = CoSimulation(system, parameter_sets, record, instances)
    result = sim.run(experiment, csv_path, progress)
    if result.error is not None and raise_on_error:
        raise result.error
    return result
