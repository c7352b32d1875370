"""FMU instances for tests, every status and every logged message seen: one FMI 2 CS instance
(:class:`FmuRunner`), one FMI 3 instance (:class:`Fmu3Runner`), model-exchange evaluations
and directional-derivative checks."""
import ctypes
from pathlib import Path


from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2Boolean, fmi2CoSimulation, fmi2Integer, fmi2Real,
                       fmi2ValueReference)

from ..master.fmi_log import FmiLogger


STATUS = ["ok", "warning", "discard", "error", "fatal"]


class FmuRunner:
    """One FMI 2 CS instance with raw status codes (nothing raises)."""

    _unzipped = {}

    def __init__(self, path, name="instance", logger=None):
        path = str(Path(path))
        self.md = read_model_description(path)
        if path not in FmuRunner._unzipped:
            FmuRunner._unzipped[path] = extract(path)
        self.unzipdir = FmuRunner._unzipped[path]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.logger = logger or FmiLogger()
        self.name = name
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.f = self.fmu._functions
        uri = Path(self.unzipdir, "resources").as_uri()
        self.logger.ensure()
        self.c = self.f["fmi2Instantiate"](name.encode(), fmi2CoSimulation, self.md.guid.encode(),
                                           uri.encode(), ctypes.byref(self.logger.callbacks), 0, 1)
        assert self.c, "fmi2Instantiate failed"
        self.t = 0.0

    def messages(self, min_status="warning"):
        return self.logger.messages(self.name, min_status)

    def setup(self, start=0.0):
        self.t = start
        return self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start, 0, 0.0)

    def set(self, **values):
        """Set variables by name (use set_many for names with brackets); returns statuses."""
        return self.set_many(values)

    def set_many(self, values):
        out = []
        for name, value in values.items():
            v = self.vars[name]
            vr = (fmi2ValueReference * 1)(v.valueReference)
            if v.type == "Real":
                out.append(self.f["fmi2SetReal"](self.c, vr, 1, (fmi2Real * 1)(value)))
            elif v.type == "Integer":
                out.append(self.f["fmi2SetInteger"](self.c, vr, 1, (fmi2Integer * 1)(value)))
            else:
                out.append(self.f["fmi2SetBoolean"](self.c, vr, 1, (fmi2Boolean * 1)(int(value))))
        return out

    def get(self, *names):
        vrs = (fmi2ValueReference * len(names))(*[self.vars[n].valueReference for n in names])
        vals = (fmi2Real * len(names))()
        st = self.f["fmi2GetReal"](self.c, vrs, len(names), vals)
        assert st == 0, f"fmi2GetReal returned {STATUS[st]}"
        return list(vals)

    def init(self, start=0.0, **params):
        st = [self.setup(start)]
        st += self.set_many(params)
        st.append(self.f["fmi2EnterInitializationMode"](self.c))
        st.append(self.f["fmi2ExitInitializationMode"](self.c))
        return st

    def step(self, h):
        st = self.f["fmi2DoStep"](self.c, self.t, h, 1)
        if st == 0:
            self.t += h
        return st

    def terminated(self):
        val = (fmi2Boolean * 1)()
        st = self.f["fmi2GetBooleanStatus"](self.c, 3, val)  # fmi2Terminated
        return st, bool(val[0])

    def free(self):
        if self.c:
            self.f["fmi2Terminate"](self.c)
            self.f["fmi2FreeInstance"](self.c)
            self.c = None


def refused_initialization(fmu, values, name="bad_param"):
    """An FMI 2 CS instance of fmu initialized with the parameter values `values`, then asked
    for one 10 ms step, then freed: (the error messages it logged, joined; the step's
    status; terminated() before the free).  For the tests that a bad parameter is named
    and the FMU then refuses to step."""
    r = FmuRunner(fmu, name)
    r.init(**values)
    msgs = " ".join(m for _, m in r.messages("error"))
    status = r.step(0.01)
    terminated = r.terminated()
    r.free()
    return msgs, status, terminated


def serialized_state_replay(runner, outputs, h=0.01, n=10):
    """The FMU state round trip of an initialized FmuRunner: n steps of h, the state saved
    and serialized, n more steps (the outputs then: `after`), the state restored from the
    serialized bytes into a fresh state object (serializing that again gives the same
    bytes), n steps again (the outputs then: `replayed`).  Every status must be OK; a
    serialized state one byte short must be refused.  Returns (after, replayed)."""
    from fmpy.fmi2 import fmi2FMUstate
    r, f, c = runner, runner.f, runner.c
    for _ in range(n):
        assert r.step(h) == 0
    state = fmi2FMUstate()
    assert f["fmi2GetFMUstate"](c, ctypes.byref(state)) == 0
    size = ctypes.c_size_t()
    assert f["fmi2SerializedFMUstateSize"](c, state, ctypes.byref(size)) == 0
    buf = (ctypes.c_char * size.value)()
    assert f["fmi2SerializeFMUstate"](c, state, buf, size) == 0
    t0 = r.t
    for _ in range(n):
        assert r.step(h) == 0
    after = r.get(*outputs)
    state2 = fmi2FMUstate()
    assert f["fmi2DeSerializeFMUstate"](c, buf, size, ctypes.byref(state2)) == 0
    assert f["fmi2SetFMUstate"](c, state2) == 0
    r.t = t0
    buf2 = (ctypes.c_char * size.value)()
    assert f["fmi2SerializeFMUstate"](c, state2, buf2, size) == 0
    assert bytes(buf2) == bytes(buf)
    for _ in range(n):
        assert r.step(h) == 0
    replayed = r.get(*outputs)
    assert f["fmi2DeSerializeFMUstate"](c, buf, ctypes.c_size_t(size.value - 1),
                                        ctypes.byref(state2)) > 1
    f["fmi2FreeFMUstate"](c, ctypes.byref(state))
    f["fmi2FreeFMUstate"](c, ctypes.byref(state2))
    return after, replayed


def model_exchange_evaluation(m, vr, iface, t, xs, u):
    """(derivatives, outputs) of an ME instance m at time t, states xs and inputs u (set
    by the interface's input names, vr: {name: value reference})."""
    n = len(xs)
    m.setTime(t)
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    m.setReal([vr[k] for k in iface.inputs], u)
    dx = (fmi2Real * n)()
    m.getDerivatives(dx, n)
    return list(dx), m.getReal([vr[k] for k in iface.outputs])


def directional_derivative_gap(m, unknowns, knowns, f, z0, eps=1e-6, relative=False):
    """The largest difference between fmi2GetDirectionalDerivative of an ME instance m
    (unknowns by knowns, one unit seed per known) and central differences (step eps) of
    f(z) = the core's (derivatives + outputs) at z0 = (states, inputs); relative: each
    difference divided by max(1, |the difference quotient|)."""
    worst = 0.0
    for j in range(len(knowns)):
        seed = [0.0] * len(knowns)
        seed[j] = 1.0
        got = list(m.getDirectionalDerivative(unknowns, knowns, seed))
        zp, zm = list(z0), list(z0)
        zp[j] += eps
        zm[j] -= eps
        fd = [(a - b) / (2 * eps) for a, b in zip(f(zp), f(zm))]
        worst = max(worst, max(abs(a - b) / (max(1.0, abs(b)) if relative else 1.0)
                               for a, b in zip(got, fd)))
    return worst


def model_exchange_instance(fmu, name, params):
    """An FMI 2.0 ME instance (fmpy's FMU2Model) of fmu with params ({name: value}, each set
    by its variable's type) in continuous-time mode after initialization at t = 0:
    (model description, instance, {name: value reference})."""
    from fmpy.fmi2 import FMU2Model
    md = read_model_description(str(fmu))
    m = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
    m.instantiate()
    variables = {v.name: v for v in md.modelVariables}
    vr = {n: v.valueReference for n, v in variables.items()}
    m.setupExperiment(startTime=0.0)
    reals = [n for n in params if variables[n].type == "Real"]
    bools = [n for n in params if variables[n].type == "Boolean"]
    ints = [n for n in params if variables[n].type == "Integer"]
    assert len(reals) + len(bools) + len(ints) == len(params), "Real, Integer, Boolean only"
    if reals:
        m.setReal([vr[n] for n in reals], [params[n] for n in reals])
    if bools:
        m.setBoolean([vr[n] for n in bools], [bool(params[n]) for n in bools])
    if ints:
        m.setInteger([vr[n] for n in ints], [int(params[n]) for n in ints])
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    return md, m, vr


class Fmu3Runner:
    """One FMI 3.0 instance (Co-Simulation, or Model Exchange with me=True) through fmpy's raw
    functions: every call returns its status (nothing raises), every logged message is kept
    (`messages`: [(status, category, message)]).  Instantiated with loggingOn = true."""

    _unzipped = {}

    def __init__(self, path, name="instance", me=False):
        from fmpy.fmi3 import (FMU3Model, FMU3Slave, fmi3InstanceEnvironment,
                               fmi3IntermediateUpdateCallback, fmi3LogMessageCallback)
        path = str(Path(path))
        self.md = read_model_description(path)
        if path not in Fmu3Runner._unzipped:
            Fmu3Runner._unzipped[path] = extract(path)
        unzipdir = Fmu3Runner._unzipped[path]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.vars.items()}
        self.me = me
        iface = self.md.modelExchange if me else self.md.coSimulation
        self.fmu = (FMU3Model if me else FMU3Slave)(
            guid=self.md.guid, unzipDirectory=unzipdir, modelIdentifier=iface.modelIdentifier,
            instanceName=name)
        self.f = self.fmu._functions
        self.messages = []
        self._cb = fmi3LogMessageCallback(self._log)
        res = (str(Path(unzipdir, "resources")) + "/").encode()
        if me:
            self.c = self.f["fmi3InstantiateModelExchange"](
                name.encode(), self.md.guid.encode(), res, False, True,
                fmi3InstanceEnvironment(), self._cb)
        else:
            self.c = self.f["fmi3InstantiateCoSimulation"](
                name.encode(), self.md.guid.encode(), res, False, True, False, False, None, 0,
                fmi3InstanceEnvironment(), self._cb, fmi3IntermediateUpdateCallback())
        assert self.c, "fmi3Instantiate failed"
        self.fmu.component = self.c
        self.nx = self.md.numberOfContinuousStates
        self.t = 0.0
        self.terminate_requested = False

    def _log(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self):
        return [m for s, _, m in self.messages if s >= 3]

    def _vrs(self, names_or_vrs):
        from fmpy.fmi3 import fmi3ValueReference
        vrs = [self.vr[n] if isinstance(n, str) else n for n in names_or_vrs]
        return (fmi3ValueReference * len(vrs))(*vrs), len(vrs)

    def set(self, values):
        """Set variables by name (each by its type); returns the statuses."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Int32
        out = []
        for name, value in values.items():
            v = self.vars[name]
            vrs, n = self._vrs([name])
            if v.type == "Float64":
                out.append(self.f["fmi3SetFloat64"](self.c, vrs, n, (fmi3Float64 * 1)(value), 1))
            elif v.type == "Int32":
                out.append(self.f["fmi3SetInt32"](self.c, vrs, n, (fmi3Int32 * 1)(int(value)), 1))
            else:
                out.append(self.f["fmi3SetBoolean"](self.c, vrs, n, (fmi3Boolean * 1)(bool(value)), 1))
        return out

    def get_status(self, fname, ctype, names_or_vrs):
        """(status, values) of fmi3Get<type> for names or value references."""
        vrs, n = self._vrs(names_or_vrs)
        buf = (ctype * n)()
        st = self.f[fname](self.c, vrs, n, buf, n)
        return st, list(buf)

    def get(self, *names):
        from fmpy.fmi3 import fmi3Float64
        st, values = self.get_status("fmi3GetFloat64", fmi3Float64, names)
        assert st == 0, f"fmi3GetFloat64 returned {STATUS[st]}: {self.errors()}"
        return values

    def init(self, params=(), start=0.0):
        """Parameters, initialization (and for ME the event update and continuous-time
        mode): the statuses of the sets, fmi3EnterInitializationMode, fmi3ExitInitializationMode."""
        st = self.set(dict(params))
        st.append(self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, start, False, 0.0))
        st.append(self.f["fmi3ExitInitializationMode"](self.c))
        self.t = start
        if self.me:
            self.terminate_requested = self.update_discrete_states()[1]
            self.f["fmi3EnterContinuousTimeMode"](self.c)
        return st

    def update_discrete_states(self):
        """(status, terminateSimulation) of fmi3UpdateDiscreteStates."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        flags = [fmi3Boolean() for _ in range(5)]
        nxt = fmi3Float64()
        st = self.f["fmi3UpdateDiscreteStates"](self.c, *[ctypes.byref(b) for b in flags],
                                                ctypes.byref(nxt))
        return st, bool(flags[1].value)

    def step(self, h):
        """(status, terminateSimulation) of fmi3DoStep from the current time."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        event, term, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        st = self.f["fmi3DoStep"](self.c, self.t, h, True, ctypes.byref(event), ctypes.byref(term),
                                  ctypes.byref(early), ctypes.byref(last))
        if st == 0:
            self.t += h
        return st, bool(term.value)

    def states(self, fname="fmi3GetContinuousStates"):
        """(status, values) of fmi3GetContinuousStates or fmi3GetContinuousStateDerivatives."""
        from fmpy.fmi3 import fmi3Float64
        buf = (fmi3Float64 * self.nx)()
        st = self.f[fname](self.c, buf, self.nx)
        return st, list(buf)

    def set_states(self, x):
        from fmpy.fmi3 import fmi3Float64
        return self.f["fmi3SetContinuousStates"](self.c, (fmi3Float64 * self.nx)(*x), self.nx)

    def free(self):
        if self.c:
            self.f["fmi3Terminate"](self.c)
            self.f["fmi3FreeInstance"](self.c)
            self.c = None


def core_parameter_message(core_class, params):
    """The message a block's FMU logs for bad parameters: '<model name>: ' and the
    ParameterError the core raises for them (AssertionError if it accepts them)."""
    from ..contract import ParameterError
    try:
        core_class(params)
    except ParameterError as exc:
        return f"{core_class.interface.model_name}: {exc}"
    raise AssertionError(f"the core accepted {params}")
