"""FMI 3.0 Model Exchange and Co-Simulation instance for a model core, on pythonfmu3's binary.

The FMUs use the C++ binary that ships with pythonfmu3 0.3.4 (``libpythonfmu-export``).  That
binary embeds the host's Python, imports the module named in ``resources/slavemodule.txt``,
finds the class by the first line of that module's *file* matching
``class <Name>(... Fmi3Slave ...):`` and calls the methods below by name, for Model Exchange
and Co-Simulation alike (it does not tell the Python side which interface was instantiated).
This module is that Python side, written for these FMUs instead of importing ``pythonfmu3``:
an FMU needs nothing at run time but the standard library.

Everything model-specific -- values, value references, the core, parameters, inputs, outputs,
errors, FMU state -- is the FMI 2 slave's (``fltrack.fmi2_runtime.BlockSlave``), inherited
unchanged, so the FMI 2 and FMI 3 FMUs of a block run the same code on the same core.  Added
here: the FMI 3 protocol (log records with a ``debug`` flag and no printf escaping, status
objects), the Model Exchange calls, and value references beyond the interface table:

    0 .. N-1          the interface table (as in FMI 2)
    N                 ``time``, the independent variable
    N+1 .. N+n        the core's continuous states ``x.<group>[..]`` in the core's order
    N+n+1 .. N+2n     their derivatives ``der(x.<group>[..])``

How errors reach the host.  The binary returns fmi3OK from every function except fmi3DoStep
unless Python raises, and then it returns fmi3Fatal after releasing the Python instance it
keeps using (later calls read freed memory).  So nothing here raises.  Every error is logged
with status fmi3Error and the real cause, the instance is marked failed, and

* Co-Simulation: fmi3DoStep returns fmi3Error (``terminateSimulation`` true);
* Model Exchange: fmi3GetContinuousStateDerivatives returns NaN for every state (no
  integrator accepts a step from it) and fmi3UpdateDiscreteStates requests termination.

Messages are *debug* records: the binary forwards them only to an instance created with
loggingOn = true (FMI 3.0: with loggingOn = false the FMU must not call logMessage).

Standard library only: this module is bundled into the FMUs.
"""
import json
import math
import sys

from .contract import ModelError
from .fmi2_runtime import ERROR, OK, BlockSlave, STATUS_NAMES, all_finite

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi3Warning status.",
    "logStatusDiscard": "Log messages with fmi3Discard status.",
    "logStatusError": "Log messages with fmi3Error status.",
    "logStatusFatal": "Log messages with fmi3Fatal status.",
    "logAll": "Log all messages.",
}

#: FMI 3 type names of the interface table's types
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def expand_states(spec):
    """[(name, unit, description)] of the continuous states from an interface's ``states``
    table of (group, size, unit, description) rows, size 1, 9 (a row-major 3x3 matrix) or n (a vector),
    in the order of the core's state vector."""
    out = []
    for group, size, unit, desc in spec:
        if size == 1:
            out.append((f"x.{group}", unit, desc))
        elif size == 9:
            out += [(f"x.{group}[{i},{j}]", unit, f"{desc}, entry ({i},{j})")
                    for i in (1, 2, 3) for j in (1, 2, 3)]
        else:
            out += [(f"x.{group}[{i}]", unit, f"{desc}, component {i}")
                    for i in range(1, size + 1)]
    return out


class LogMsg:
    """A log record as pythonfmu3's binary reads it (attributes msg, category, status, debug)."""
    __slots__ = ("status", "category", "msg", "debug")

    def __init__(self, status, category, msg, debug=True):
        self.status = status
        self.category = category
        self.msg = msg
        self.debug = debug


class StepResult:
    """What fmi3DoStep reads back: ``status`` (an fmi3Status) and ``terminateSimulation``.
    (The binary ignores eventHandlingNeeded and earlyReturn: they stay as the host set them.)"""
    __slots__ = ("status", "eventHandlingNeeded", "terminateSimulation", "earlyReturn")

    def __init__(self, status, terminate):
        self.status = status
        self.eventHandlingNeeded = False
        self.terminateSimulation = terminate
        self.earlyReturn = False


class DiscreteStatesResult:
    """What fmi3UpdateDiscreteStates reads back, under the names the binary looks for (a
    missing attribute leaves the host's variable unwritten)."""
    __slots__ = ("discreteStatesNeedUpdate", "terminateSimulation",
                 "nominalContinuousStatesChanged", "valuesOfContinuousStatesChanged",
                 "nextEventTimeDefined", "nextEventTime")

    def __init__(self, terminate):
        self.discreteStatesNeedUpdate = False
        self.terminateSimulation = terminate
        self.nominalContinuousStatesChanged = False
        self.valuesOfContinuousStatesChanged = False
        self.nextEventTimeDefined = False
        self.nextEventTime = 0.0


class _UInt64:
    """fmi3GetUInt64 reads ``item.value`` of each returned item."""
    __slots__ = ("value",)

    def __init__(self, value=0):
        self.value = value


_STEP_OK = StepResult(OK, False)
_STEP_FAILED = StepResult(ERROR, True)
_CONTINUE = DiscreteStatesResult(False)
_TERMINATE = DiscreteStatesResult(True)


class Fmi3Slave:
    """The protocol of pythonfmu3's binary that is not model-specific (a mixin placed before
    the FMI 2 slave): log records, the log queue, FMU state to and from bytes."""

    def _get_log_queue(self):
        return self.log_queue

    def log(self, status, msg):
        # FMI 3's logMessage has no format arguments: the message goes through as it is
        category = "logStatus" + STATUS_NAMES.get(status, "ok").capitalize()
        if category not in LOG_CATEGORIES:
            category = "logAll"
        self.log_queue.append(LogMsg(status, category, msg, True))

    @staticmethod
    def _fmu_state_to_bytes(state):
        # called on the class: an exception here would be fmi3Fatal, so none escapes
        try:
            return json.dumps(state).encode("utf-8")
        except Exception as exc:
            return json.dumps({"invalid": f"cannot serialize: {type(exc).__name__}: {exc}"}).encode()

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            state = json.loads(data.decode("utf-8"))
            if not isinstance(state, dict):
                raise ValueError("not a JSON object")
            return state
        except Exception as exc:
            return {"invalid": f"not a serialized FMU state of this FMU ({type(exc).__name__}: {exc})"}


class BlockSlave3(Fmi3Slave, BlockSlave):
    """Generic FMI 3 ME + CS instance for a model core.

    A block's fmi3.py subclasses this and sets ``core_class`` (as in fmi2.py) and
    ``time_in_outputs`` (False if the core's outputs do not depend on t explicitly; only
    the model description uses it).  The names of the continuous states come from the
    core's interface (``interface.states``, see :func:`expand_states`).
    """

    core_class = None
    time_in_outputs = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # the binary inserts the resources folder at sys.path[0] on every instantiation (after
        # importing this module): take it out again, so sys.path does not grow per instance
        res = kwargs.get("resources")
        if res and sys.path and sys.path[0] == res:
            del sys.path[0]
        n_table = len(self._vars)
        self._n = n = self.core_class.n_states
        self._state_names = [s[0] for s in expand_states(self.core_class.interface.states)]
        self._time_vr = n_table
        self._x_vr0 = n_table + 1
        self._der_vr0 = n_table + 1 + n
        self._n_vrs = n_table + 1 + 2 * n
        self._real_set = self._by_type["Real"]
        self._nan = [math.nan] * n
        self._nominals = [1.0] * n
        # the binary drops fmi3EnterInitializationMode's startTime: until fmi3SetTime (ME) or
        # the first fmi3DoStep (CS) says otherwise, time starts at the default experiment's
        self._start_time = self._time = float(self._iface.default_experiment.get("startTime", 0.0))
        self._der = None          # cached derivatives (None: to be computed)
        self._advanced = False    # a doStep succeeded (the start time is then fixed)
        self._time_set = False    # fmi3SetTime was called
        self._refused = False     # "cannot evaluate derivatives" was logged

    # ------------------------------------------------------------ life cycle
    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        self._der = None

    # ------------------------------------------------------------ Co-Simulation
    def do_step(self, current_time, step_size):
        try:
            if not (self._advanced or self._time_set) and current_time != self._time:
                self._start_time = self._time = current_time  # the first step fixes the start
                self._stale = True
            ok = self._do_step(current_time, step_size)
        except Exception as exc:
            self._internal("doStep", exc)
            ok = False
        self._der = None
        if ok:
            self._advanced = True
            return _STEP_OK
        return _STEP_FAILED

    # ------------------------------------------------------------ Model Exchange
    def get_number_of_continuous_states(self):
        return self._n

    def get_number_of_event_indicators(self):
        return 0

    def get_event_indicators(self):
        return []

    def get_nominals_of_continuous_states(self, size):
        return self._nominals if size == self._n else [1.0] * size

    def set_time(self, time):
        if not self._initialized:
            self._start_time = time  # the core (re)built at exitInitializationMode starts here
        if time != self._time:
            self._time = time
            self._stale = True
            self._der = None
        self._time_set = True

    def get_continuous_states(self):
        if self._params_dirty:
            self._ensure_core()
        return self._x if self._x is not None else self._nan

    def set_continuous_states(self, values):
        try:
            if values == self._x:
                return
            name = self._iface.model_name
            if self._params_dirty:
                self._ensure_core()
            if self._core is None:
                self.log(ERROR, f"{name}: cannot set the continuous states: "
                         + (self._param_error or "the model is not initialized"))
                return
            if len(values) != self._n:
                self._fail(f"{name}: fmi3SetContinuousStates: {len(values)} values for "
                           f"{self._n} continuous states")
                return
            if not all_finite(values):
                bad = [f"{n} = {v!r}" for n, v in zip(self._state_names, values) if not math.isfinite(v)]
                self._fail(f"{name}: fmi3SetContinuousStates: state {', '.join(bad[:4])}"
                           f"{' ...' if len(bad) > 4 else ''} is not finite (at t = {self._time:.6g} s)")
                return
            self._x = values
            self._stale = True
            self._der = None
        except Exception as exc:
            self._internal("setContinuousStates", exc)

    def get_continuous_state_derivatives(self):
        d = self._der
        if d is None:
            try:
                d = self._derivatives()
            except Exception as exc:
                self._internal("getContinuousStateDerivatives", exc)
                d = self._nan
            self._der = d
        return d

    def _derivatives(self):
        name = self._iface.model_name
        if self._params_dirty:
            self._ensure_core()
        why = None
        if self._core is None:
            why = self._param_error or "the model is not initialized"
        elif self._failed is not None:
            why = self._failed
        elif self._bad_inputs:
            for msg in self._bad_inputs.values():
                self.log(ERROR, msg)
            self._failed = next(iter(self._bad_inputs.values()))
            return self._nan
        if why is not None:
            if not self._refused:
                self._refused = True
                self.log(ERROR, f"{name}: cannot evaluate the derivatives (NaN returned): "
                         f"{self._unprefixed(why)}")
            return self._nan
        try:
            d = self._core.derivatives(self._time, self._x, self._inputs())
        except ModelError as exc:
            self._fail(f"{name}: {exc}")
            return self._nan
        if not all_finite(d):
            bad = [n for n, v in zip(self._state_names, d) if not math.isfinite(v)]
            self._fail(f"{name}: the derivatives of {', '.join(bad[:4])}{' ...' if len(bad) > 4 else ''} "
                       f"are not finite at t = {self._time:.6g} s (the state diverged)")
            return self._nan
        return d

    def update_discrete_states(self):
        try:
            if self._params_dirty:
                self._ensure_core()
            if self._bad_inputs and self._failed is None:
                for msg in self._bad_inputs.values():
                    self.log(ERROR, msg)
                self._failed = next(iter(self._bad_inputs.values()))
            why = self._param_error or self._failed
            if why is None:
                return _CONTINUE
            self.log(ERROR, f"{self._iface.model_name}: requesting termination: "
                     f"{self._unprefixed(why)}")
        except Exception as exc:
            self._internal("updateDiscreteStates", exc)
        return _TERMINATE

    def _unprefixed(self, msg):
        prefix = f"{self._iface.model_name}: "
        return msg[len(prefix):] if msg.startswith(prefix) else msg

    # ------------------------------------------------------------ get / set
    def get_float64(self, vrs):
        if self._real_set.issuperset(vrs):  # interface variables only: the FMI 2 fast path
            return self.get_real(vrs)
        try:
            return self._get_extended(vrs)
        except Exception as exc:
            self._internal("getFloat64", exc)
            return [math.nan] * len(vrs)

    def _get_extended(self, vrs):
        if self._stale:
            self._refresh()
        out = []
        n_table, x0, d0, end = self._time_vr, self._x_vr0, self._der_vr0, self._n_vrs
        x = self._x
        for vr in vrs:
            if vr < n_table:
                if vr < 0 or self._vars[vr].type != "Real":
                    self._bad_refs("fmi3GetFloat64", [vr], "Real")
                    out.append(0.0)
                else:
                    out.append(self._values[vr])
            elif vr == n_table:
                out.append(self._time)
            elif vr < d0:
                out.append(x[vr - x0] if x is not None else math.nan)
            elif vr < end:
                out.append(self.get_continuous_state_derivatives()[vr - d0])
            else:
                self._bad_refs("fmi3GetFloat64", [vr], "Real")
                out.append(0.0)
        return out

    def set_float64(self, vrs, values):
        try:
            if self._input_set.issuperset(vrs):  # inputs only (the common case)
                if not self._bad_inputs:
                    sl = self._in_slice
                    v = self._values
                    if sl is not None and vrs == self._in_vrs:
                        if v[sl[0]:sl[1]] == values:
                            return  # unchanged: outputs and derivatives stay valid
                    elif [v[i] for i in vrs] == values:
                        return
                self.set_real(vrs, values)
            else:
                for vr in vrs:
                    if self._time_vr <= vr < self._n_vrs:
                        self._fail(f"{self._iface.model_name}: fmi3SetFloat64: '{self._extra_name(vr)}' "
                                   f"{self._extra_role(vr)}")
                        return
                self._set_general("fmi3SetFloat64", vrs, values, "Real")
            self._der = None
        except Exception as exc:
            self._internal("setFloat64", exc)

    def _extra_name(self, vr):
        if vr == self._time_vr:
            return "time"
        if vr < self._der_vr0:
            return self._state_names[vr - self._x_vr0]
        return f"der({self._state_names[vr - self._der_vr0]})"

    def _extra_role(self, vr):
        if vr == self._time_vr:
            return "is the independent variable: set it with fmi3SetTime"
        if vr < self._der_vr0:
            return "is a continuous state: set it with fmi3SetContinuousStates"
        return "is a state derivative and cannot be set"

    def _bad_refs(self, fname, vrs, typ):
        n = len(self._vars)
        want = FMI3_TYPES.get(typ, typ)
        name = self._iface.model_name
        for i in vrs:
            if n <= i < self._n_vrs:
                have, label = "Float64", self._extra_name(i)
            elif 0 <= i < n:
                have, label = FMI3_TYPES[self._vars[i].type], self._vars[i].name
            else:
                self._fail(f"{name}: {fname}: unknown value reference {i}")
                return
            if have != want:
                self._fail(f"{name}: {fname}: '{label}' (value reference {i}) is of type {have}, "
                           f"not {want}")
                return

    def get_int32(self, vrs):
        if not self._by_type["Integer"].issuperset(vrs):
            self._bad_refs("fmi3GetInt32", vrs, "Integer")
            return [0] * len(vrs)
        return [int(self._values[i]) for i in vrs]

    def set_int32(self, vrs, values):
        self._set_general("fmi3SetInt32", vrs, [int(x) for x in values], "Integer")
        self._der = None

    def get_boolean(self, vrs):
        if not self._by_type["Boolean"].issuperset(vrs):
            self._bad_refs("fmi3GetBoolean", vrs, "Boolean")
            return [False] * len(vrs)
        return [bool(self._values[i]) for i in vrs]

    def set_boolean(self, vrs, values):
        self._set_general("fmi3SetBoolean", vrs, [bool(x) for x in values], "Boolean")
        self._der = None

    def get_int64(self, vrs):
        if vrs:
            self._bad_refs("fmi3GetInt64", vrs, "Int64")
        return [0] * len(vrs)

    def set_int64(self, vrs, values):
        if vrs:
            self._bad_refs("fmi3SetInt64", vrs, "Int64")

    def get_uint64(self, vrs):
        if vrs:
            self._bad_refs("fmi3GetUInt64", vrs, "UInt64")
        return [_UInt64() for _ in vrs]

    def set_uint64(self, vrs, values):
        if vrs:
            self._bad_refs("fmi3SetUInt64", vrs, "UInt64")

    def get_string(self, vrs):
        if vrs:
            self._bad_refs("fmi3GetString", vrs, "String")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        if vrs:
            self._bad_refs("fmi3SetString", vrs, "String")

    # ------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        """The FMI 2 slave's complete snapshot plus what FMI 3 adds (replay is bit-identical;
        the derivatives are recomputed, deterministically, from the restored values)."""
        state = super()._get_fmu_state()
        state["fmi3"] = {"model": self._iface.model_name, "advanced": self._advanced,
                         "time_set": self._time_set, "refused": self._refused}
        return state

    def _set_fmu_state(self, state):
        name = self._iface.model_name
        try:
            if "invalid" in state:
                self._fail(f"{name}: fmi3SetFMUState: {state['invalid']}")
                return
            extra = state.get("fmi3")
            if not isinstance(extra, dict) or extra.get("model") != name \
                    or len(state.get("values", ())) != len(self._vars):
                self._fail(f"{name}: fmi3SetFMUState: not an FMU state of {name}")
                return
            super()._set_fmu_state(state)
            self._advanced = extra["advanced"]
            self._time_set = extra["time_set"]
            self._refused = extra["refused"]
            self._der = None
        except Exception as exc:
            self._internal("setFMUState", exc)
