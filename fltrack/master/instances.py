"""The instances the co-simulation master steps: an FMI 2.0 Co-Simulation FMU
(:class:`FmuInstance`), an FMI 3.0 Co-Simulation FMU (:class:`Fmu3Instance`), a Model
Exchange FMU wrapped in an integrator of the master's
(:class:`fltrack.master.model_exchange.MeCsInstance`) or, for the direct loop of fltrack's
own models, a model core in this process (:class:`CoreInstance`).  All have the same
protocol: instantiate, setup, set_parameters, configure(inputs, outputs), enter_init,
exit_init, set_inputs, get_outputs, do_step, save_state / restore_state / free_state, close."""
import ctypes
import math
import os
from functools import partial
from operator import itemgetter
from pathlib import Path

from .. import blocks
from . import typed_io
from .errors import MasterError, Terminated
from .fmi_log import FMI_DISCARD, FMI_WARNING, STATUS
from .model_info import model_info_from_fmu


def core_for(ref):
    """The model core class of one of fltrack's blocks, by model name ('fltrack_plant'),
    block name ('plant') or the path of one of fltrack's FMUs (read for its modelName,
    else taken by file stem).  MasterError for a model fltrack did not write."""
    name = str(ref)
    if isinstance(ref, Path) or name.endswith(".fmu"):
        path = Path(ref)
        name = path.stem
        if path.is_file():
            name = model_info_from_fmu(path).model_name
    block = blocks.by_model_name(name) or blocks.by_model_name(f"fltrack_{name}")
    if block is None:
        raise MasterError(f"no in-process model core for '{ref}': the core loop runs only "
                          f"fltrack's own models ({', '.join(b.model_name for b in blocks.BLOCKS)})")
    return block.core_class


def load_fmu(cls, **kwargs):
    """An fmpy FMU object (FMU2Slave, FMU3Slave, FMU2Model, ...) of an unpacked FMU, the
    working directory kept: fmpy changes into the FMU's binaries folder to load the library
    and changes back only if loading succeeds -- after a failure the process would stay in
    a folder that is removed with the unpacked FMU (os.getcwd() then fails everywhere)."""
    cwd = os.getcwd()
    try:
        return cls(**kwargs)
    finally:
        os.chdir(cwd)


#: a C function returning int, called with ctypes objects only (see FmuInstance.configure)
_INT_FUNCTION = ctypes.CFUNCTYPE(ctypes.c_int)
_double = ctypes.c_double
_TRUE = ctypes.c_int(1)


def _raw_call(function):
    """The C function behind one of fmpy's ctypes functions, without argument conversion:
    every argument must be passed as the ctypes object of its C type (arrays for pointers).
    The function's library stays loaded as long as the fmpy object that loaded it."""
    return _INT_FUNCTION(ctypes.cast(function, ctypes.c_void_p).value)


#: fmi2StatusKind values (fmi2FunctionTypes.h)
_FMI2_LAST_SUCCESSFUL_TIME, _FMI2_TERMINATED = 2, 3


class FmuInstance:
    """One FMI 2.0 CS instance, with batched get/set on preallocated arrays."""

    def __init__(self, name, path, info, unzipdir, logger):
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.path = path
        self.info = info
        self._logger = logger
        try:
            self.fmu = load_fmu(FMU2Slave, guid=info.guid, unzipDirectory=unzipdir,
                                modelIdentifier=info.model_identifier, instanceName=name)
        except Exception as exc:
            raise MasterError(f"component '{name}': cannot load {path}: {exc}", component=name) from None
        self._raw = self.fmu._functions
        self.component = None
        self._initialized = False   # after ExitInitializationMode: fmiXTerminate is allowed

    def _check(self, status, fname, t=None, variable=None):
        if status > FMI_WARNING:
            when = "" if t is None else f" at t = {t:.6g} s"
            raise MasterError(f"component '{self.name}' ({Path(self.path).name}): {fname} returned "
                              f"{STATUS[status]}{when}", component=self.name, variable=variable,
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
        self._initialized = True

    def configure(self, inputs, outputs):
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference
        v = self.info.variables
        self._n_in, self._n_out = len(inputs), len(outputs)
        self._in_vr = (fmi2ValueReference * len(inputs))(*[v[n].vr for n in inputs])
        self._in_val = (fmi2Real * len(inputs))()
        self._out_vr = (fmi2ValueReference * len(outputs))(*[v[n].vr for n in outputs])
        self._out_val = (fmi2Real * len(outputs))()
        self._inputs = inputs
        # The stepping hot path calls the three functions through prototypes without
        # argtypes, every argument a ctypes object built here once and bound with
        # functools.partial: fmpy's prototypes check and convert each argument on every call
        # (POINTER(fmi2ValueReference), size_t, ...), about 0.5 us of a 0.8 us fmi2GetReal
        # (benchmarks/bench_compiled_loop.py).  The same C functions get the same values.
        comp = ctypes.c_void_p(self.component)
        self._set = partial(_raw_call(self._raw["fmi2SetReal"]), comp, self._in_vr,
                            ctypes.c_size_t(self._n_in), self._in_val)
        self._get = partial(_raw_call(self._raw["fmi2GetReal"]), comp, self._out_vr,
                            ctypes.c_size_t(self._n_out), self._out_val)
        self._step = partial(_raw_call(self._raw["fmi2DoStep"]), comp)
        typed_io.attach(self, self._raw, self.component, inputs, outputs, False)

    def set_inputs(self, values, t):
        if self._n_in:
            self._in_val[:] = values
            self.set_buffered_inputs(t)

    def set_buffered_inputs(self, t):
        """fmi2SetReal of the input buffer as it is (see :func:`direct_inputs`)."""
        st = self._set()
        if st > FMI_WARNING:
            self._check(st, "fmi2SetReal", t)

    def get_outputs(self, t):
        if not self._n_out:
            return []
        st = self._get()
        if st > FMI_WARNING:
            self._check(st, "fmi2GetReal", t)
        return self._out_val  # reused buffer: read before the next get of this instance

    def do_step(self, t, h):
        # noSetFMUStatePriorToCurrentCommunicationPoint = fmi2True
        st = self._step(_double(t), _double(h), _TRUE)
        if st > FMI_WARNING:
            self.step_status(st, t)

    def step_status(self, st, t):
        """What a fmi2DoStep status above fmi2Warning means: Terminated (the FMU asks to end
        at its last successful time) or the MasterError of the failure."""
        if st == FMI_DISCARD:
            self._discarded(t)
        self._check(st, "fmi2DoStep", t)

    def raw_calls(self):
        """The stepping hot path's C calls of this instance, prebuilt (configure): (set the
        input buffer, do a step (t, h as c_double; fmi2True), get into the output buffer);
        each returns the fmi2Status, which the caller hands to set_status, step_status or
        get_status above fmi2Warning.  set/get are None without inputs/outputs.  None for an
        instance with typed reads or writes (Integer, Boolean: typed_io.attach)."""
        if "get_outputs" in self.__dict__ or "set_buffered_inputs" in self.__dict__:
            return None
        return (self._set if self._n_in else None, self._step, self._get if self._n_out else None)

    def set_status(self, st, t):
        self._check(st, "fmi2SetReal", t)

    def get_status(self, st, t):
        self._check(st, "fmi2GetReal", t)

    def _discarded(self, t):
        """fmi2DoStep returned fmi2Discard: Terminated if fmi2GetBooleanStatus(fmi2Terminated)
        says the FMU asks to end the simulation (at fmi2LastSuccessfulTime), else nothing (the
        caller reports the discarded step).  An FMU that logged an error has failed, whatever
        it says (fltrack's pythonfmu FMUs: fmi2Discard, terminated, the error logged)."""
        if self._logger.errors_of(self.name):   # a failure (fltrack's FMUs fail this way)
            return
        flag, last = ctypes.c_int(0), ctypes.c_double(t)
        st = self._raw["fmi2GetBooleanStatus"](self.component, _FMI2_TERMINATED, ctypes.byref(flag))
        if st > FMI_WARNING or not flag.value:
            return
        if self._raw["fmi2GetRealStatus"](self.component, _FMI2_LAST_SUCCESSFUL_TIME,
                                          ctypes.byref(last)) > FMI_WARNING:
            last.value = t
        raise Terminated(self.name, Path(self.path).name, last.value,
                         "fmi2DoStep returned fmi2Discard, fmi2Terminated is true",
                         self._logger.messages(self.name, "ok")[-5:])   # its last words, info too

    def reset(self):
        """fmi2Terminate (its status is not needed: a failed run may end in error), then
        fmi2Reset: the instance as after fmi2Instantiate (MasterError if that fails)."""
        if self._initialized:   # fmi2Terminate: not in Instantiated or Initialization Mode
            self._raw["fmi2Terminate"](self.component)
        self._initialized = False
        self._check(self._raw["fmi2Reset"](self.component), "fmi2Reset")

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
                if self._initialized:
                    self._raw["fmi2Terminate"](self.component)
            finally:
                self._raw["fmi2FreeInstance"](self.component)
                self._initialized = False
                self.component = None
        try:
            self.fmu.freeLibrary()
        except Exception:
            pass


#: FMI 3 setters by the fmi_type of a variable, and the ctypes type of their values
_FMI3_SETTERS = {"Float64": ("fmi3SetFloat64", ctypes.c_double),
                 "Float32": ("fmi3SetFloat32", ctypes.c_float),
                 "Int64": ("fmi3SetInt64", ctypes.c_int64), "Int32": ("fmi3SetInt32", ctypes.c_int32),
                 "Int16": ("fmi3SetInt16", ctypes.c_int16), "Int8": ("fmi3SetInt8", ctypes.c_int8),
                 "UInt64": ("fmi3SetUInt64", ctypes.c_uint64),
                 "UInt32": ("fmi3SetUInt32", ctypes.c_uint32),
                 "UInt16": ("fmi3SetUInt16", ctypes.c_uint16),
                 "UInt8": ("fmi3SetUInt8", ctypes.c_uint8),
                 "Boolean": ("fmi3SetBoolean", ctypes.c_bool),
                 "Enumeration": ("fmi3SetInt64", ctypes.c_int64)}


def fmi3_set(f, c, v, value):
    """(status, function name) of setting one FMI 3 variable v (a ModelVar) to value, by the
    variable's own type (an integer literal for a Float64 is a float)."""
    fname, ctype = _FMI3_SETTERS.get(v.fmi_type or "Float64", (None, None))
    if fname is None:
        return None, f"type {v.fmi_type}"
    if ctype in (ctypes.c_double, ctypes.c_float):
        value = float(value)
    elif ctype is ctypes.c_bool:
        value = bool(value)
    else:
        value = int(value)
    st = f[fname](c, (ctypes.c_uint32 * 1)(v.vr), 1, (ctype * 1)(value), 1)
    return st, fname


class Fmu3Instance:
    """One FMI 3.0 Co-Simulation instance (fmi3DoStep), with batched get/set of Float64."""

    def __init__(self, name, path, info, unzipdir, logger):
        from fmpy.fmi3 import FMU3Slave
        self.name, self.path, self.info, self._logger = name, path, info, logger
        try:
            self.fmu = load_fmu(FMU3Slave, guid=info.guid, unzipDirectory=unzipdir,
                                modelIdentifier=info.model_identifier, instanceName=name)
        except Exception as exc:
            raise MasterError(f"component '{name}': cannot load {path}: {exc}", component=name) from None
        self._raw = self.fmu._functions
        self.component = None
        self._initialized = False   # after ExitInitializationMode: fmiXTerminate is allowed
        self._log3 = None

    def _check(self, status, fname, t=None, variable=None):
        if status > FMI_WARNING:
            when = "" if t is None else f" at t = {t:.6g} s"
            raise MasterError(f"component '{self.name}' ({Path(self.path).name}): {fname} returned "
                              f"{STATUS[status] if 0 <= status < len(STATUS) else status}{when}",
                              component=self.name, variable=variable, time=t,
                              log=self._logger.messages(self.name))

    def instantiate(self):
        from fmpy.fmi3 import fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback
        self._log3 = self._logger.fmi3_callback(self.name)
        res = str(Path(self.fmu.unzipDirectory, "resources")) + "/"
        self.component = self._raw["fmi3InstantiateCoSimulation"](
            self.name.encode(), self.info.guid.encode(), res.encode(), False, True, False, False,
            None, 0, fmi3InstanceEnvironment(), self._log3.callback,
            fmi3IntermediateUpdateCallback())
        if not self.component:
            raise MasterError(f"component '{self.name}': fmi3InstantiateCoSimulation of "
                              f"{self.path} failed", component=self.name,
                              log=self._logger.messages(self.name))
        self.fmu.component = self.component

    def setup(self, start, stop):
        self._start, self._stop = start, stop

    def set_parameters(self, params):
        self._given = {var: p.value for var, p in params.items()}
        scalars, arrays = typed_io.array_values(self.info, self._given)
        for arr, values in arrays:
            st, fname = typed_io.fmi3_set_array(self._raw, self.component, arr, values)
            self._check(st, f"{fname}('{arr.name}')", variable=arr.name)
        for var in scalars:
            p = params[var]
            v = self.info.variables[var]
            st, fname = fmi3_set(self._raw, self.component, v, p.value)
            if st is None:
                raise MasterError(f"parameter '{self.name}.{var}': {fname} is not supported",
                                  component=self.name, variable=var)
            self._check(st, f"{fname}('{var}')", variable=var)

    def enter_init(self):
        st = self._raw["fmi3EnterInitializationMode"](self.component, False, 0.0, self._start,
                                                      True, self._stop)
        self._check(st, "fmi3EnterInitializationMode", self._start)

    def exit_init(self):
        self._check(self._raw["fmi3ExitInitializationMode"](self.component),
                    "fmi3ExitInitializationMode", self._start)
        self._initialized = True

    def configure(self, inputs, outputs):
        v = self.info.variables
        self._n_in, self._n_out = len(inputs), len(outputs)
        self._in_vr = (ctypes.c_uint32 * max(1, len(inputs)))(*[v[n].vr for n in inputs])
        self._in_val = (ctypes.c_double * max(1, len(inputs)))()
        self._out_vr = (ctypes.c_uint32 * max(1, len(outputs)))(*[v[n].vr for n in outputs])
        self._out_val = (ctypes.c_double * max(1, len(outputs)))()
        self._flags = [ctypes.c_bool() for _ in range(3)]
        self._last = ctypes.c_double()
        # prebuilt ctypes arguments, as FmuInstance.configure explains
        comp, n_in, n_out = ctypes.c_void_p(self.component), ctypes.c_size_t(self._n_in), \
            ctypes.c_size_t(self._n_out)
        self._set = partial(_raw_call(self._raw["fmi3SetFloat64"]), comp, self._in_vr, n_in,
                            self._in_val, n_in)
        self._get = partial(_raw_call(self._raw["fmi3GetFloat64"]), comp, self._out_vr, n_out,
                            self._out_val, n_out)
        self._flag_refs = [ctypes.byref(b) for b in self._flags] + [ctypes.byref(self._last)]
        # noSetFMUStatePriorToCurrentPoint = false, then the four flags it returns
        self._step = partial(_raw_call(self._raw["fmi3DoStep"]), comp)
        self._step_flags = (ctypes.c_bool(False), *self._flag_refs)
        typed_io.attach(self, self._raw, self.component, inputs, outputs, True,
                        getattr(self, "_given", None))

    def set_inputs(self, values, t):
        if self._n_in:
            self._in_val[:self._n_in] = values
            self.set_buffered_inputs(t)

    def set_buffered_inputs(self, t):
        """fmi3SetFloat64 of the input buffer as it is (see :func:`direct_inputs`)."""
        st = self._set()
        if st > FMI_WARNING:
            self._check(st, "fmi3SetFloat64", t)

    def get_outputs(self, t):
        if not self._n_out:
            return []
        st = self._get()
        if st > FMI_WARNING:
            self._check(st, "fmi3GetFloat64", t)
        return self._out_val  # reused buffer: read before the next get of this instance

    def do_step(self, t, h):
        st = self._step(_double(t), _double(h), *self._step_flags)
        if st > FMI_WARNING:
            self._check(st, "fmi3DoStep", t)
        _, terminate, early = self._flags
        if terminate.value and self._logger.errors_of(self.name):   # a failure, not an end
            raise MasterError(f"component '{self.name}' ({Path(self.path).name}): fmi3DoStep "
                              f"reported an error and asked to terminate at t = {t + h:.6g} s",
                              component=self.name, time=t, log=self._logger.messages(self.name))
        if terminate.value:
            raise Terminated(self.name, Path(self.path).name, self._last.value,
                             "fmi3DoStep's terminateSimulation",
                             self._logger.messages(self.name, "ok")[-5:])   # its last words
        if early.value:
            raise MasterError(f"component '{self.name}': fmi3DoStep returned early at t = "
                              f"{self._last.value:.6g} s although early return was not allowed",
                              component=self.name, time=t)

    def save_state(self):
        from fmpy.fmi3 import fmi3FMUState
        state = fmi3FMUState()
        st = self._raw["fmi3GetFMUState"](self.component, ctypes.byref(state))
        if st > FMI_WARNING or not self.info.can_get_state:
            raise MasterError(f"component '{self.name}': fmi3GetFMUState failed or is not "
                              "supported; the adaptive step needs FMUs that can save their state",
                              component=self.name, log=self._logger.messages(self.name))
        return state

    def restore_state(self, state):
        self._check(self._raw["fmi3SetFMUState"](self.component, state), "fmi3SetFMUState")

    def reset(self):
        """fmi3Terminate, then fmi3Reset (see FmuInstance.reset)."""
        if self._initialized:   # fmi3Terminate: not in Instantiated or Initialization Mode
            self._raw["fmi3Terminate"](self.component)
        self._initialized = False
        self._check(self._raw["fmi3Reset"](self.component), "fmi3Reset")

    def free_state(self, state):
        self._raw["fmi3FreeFMUState"](self.component, ctypes.byref(state))

    def close(self):
        if self.component:
            try:
                if self._initialized:
                    self._raw["fmi3Terminate"](self.component)
            finally:
                self._raw["fmi3FreeInstance"](self.component)
                self._initialized = False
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

    def reset(self):
        iface = self._iface
        self._params = {n: iface.var(n).start for n in iface.parameters}
        self._u = [iface.var(n).start for n in iface.inputs]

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
        from ..contract import ParameterError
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
        from ..contract import ModelError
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
        # inputs or parameters being recorded, as the FMUs give them (typed_io: an Integer
        # as an int, a Boolean as 0 / 1)
        return [y[i] if i is not None else typed_io.as_recorded(
                    self.info.variables[n].type, self._params[n] if n in self._params
                    else self._u[self._iface.inputs.index(n)])
                for i, n in zip(self._out_pos, self._out_names)]

    def do_step(self, t, h):
        from ..contract import ModelError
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

    @property
    def inputs(self) -> list:
        """The core's input vector (interface order): start values, parameter-set values,
        then what set_inputs wrote."""
        return self._u

    def free_state(self, state):
        pass

    def close(self):
        pass
