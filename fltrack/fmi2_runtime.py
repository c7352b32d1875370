"""FMI 2.0 Co-Simulation adapter for a model core, on pythonfmu's binary.

The FMUs use the C binary that ships with pythonfmu 0.7.0 (``libpythonfmu-export``).
That binary embeds the host's Python, imports the module named in
``resources/slavemodule.txt`` and drives the class it finds whose MRO contains a class
named ``Fmi2Slave``, calling the methods defined below by name.  This module is that
Python side, written for these FMUs instead of importing the ``pythonfmu`` package, so an
FMU needs nothing at run time but the standard library, and every bundled module has a
name unique to its FMU (one interpreter is shared by all FMUs in a process).

How errors reach the host.  The binary turns a Python exception into fmi2Fatal and then
destroys the Python object, so nothing here may raise.  Instead every error is logged with
status fmi2Error and the real cause (variable, value, time), the instance is marked failed,
and the next ``fmi2DoStep`` returns False, which the binary reports as fmi2Discard with
``fmi2Terminated`` status true: the slave refuses to go on.  A host must therefore
instantiate with loggingOn = true to see the messages (the binary drops them otherwise).

Standard library only: this module is bundled into the FMUs.
"""
import json
import math
import traceback
from operator import itemgetter

from .contract import ModelError, ParameterError

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = {OK: "ok", WARNING: "warning", DISCARD: "discard", ERROR: "error", FATAL: "fatal"}

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}


class LogMsg:
    """A log record as the binary reads it (attributes msg, category, status)."""
    __slots__ = ("status", "category", "msg")

    def __init__(self, status, category, msg):
        self.status = status
        self.category = category
        self.msg = msg


class Fmi2Slave:
    """The method protocol of pythonfmu's binary (the class name is what it looks for)."""

    def __init__(self, **kwargs):
        self.instance_name = kwargs.get("instance_name", "")
        self.resources = kwargs.get("resources")
        self.log_queue = []

    def _get_log_queue(self):
        return self.log_queue

    def log(self, status, msg):
        # the binary hands msg to the host's printf-style logger as the format string
        msg = msg.replace("%", "%%")
        category = "logStatus" + STATUS_NAMES.get(status, "ok").capitalize()
        if category not in LOG_CATEGORIES:
            category = "logAll"
        self.log_queue.append(LogMsg(status, category, msg))

    @staticmethod
    def _fmu_state_to_bytes(state):
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        return json.loads(data.decode("utf-8"))


class BlockSlave(Fmi2Slave):
    """Generic FMI 2 CS slave for a model core.

    A block's fmi2.py subclasses this and sets ``core_class``; the interface table
    (``core_class.interface``) gives the variables and their value references (the
    position in the table).  The core provides ``initial_state()``,
    ``step(t, h, x, u)`` and ``outputs(t, x, u)`` on flat lists in table order.
    """

    core_class = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        iface = self.core_class.interface
        self._iface = iface
        self._vars = iface.variables
        self._values = [(v.start if v.start is not None else 0.0) for v in iface.variables]
        self._in_vrs = list(iface.input_vrs)
        self._out_vrs = list(iface.output_vrs)
        self._input_set = frozenset(iface.input_vrs)
        self._param_set = frozenset(iface.parameter_vrs)
        self._by_type = {t: frozenset(i for i, v in enumerate(iface.variables) if v.type == t)
                         for t in ("Real", "Integer", "Boolean")}
        self._feedthrough = iface.has_feedthrough
        self._in_slice = _contiguous(self._in_vrs)    # inputs and outputs are contiguous
        self._out_slice = _contiguous(self._out_vrs)  # blocks of the table: slices are fast
        self._get_vrs = self._set_vrs = None          # last value-reference lists seen
        self._getter = None
        self._set_whole = False
        self._core = None
        self._core_key = None
        self._x = None
        self._time = 0.0
        self._start_time = 0.0
        self._stale = True        # outputs must be recomputed before the next get
        self._failed = None       # message once the instance cannot go on
        self._bad_inputs = {}     # vr -> message, for non-finite input values
        self._param_error = None  # message while the parameters are unusable
        self._params_dirty = True # the core must be (re)built from the parameters
        self._initialized = False

    # ------------------------------------------------------------ errors
    def _fail(self, msg):
        if self._failed is None:
            self._failed = msg
        self.log(ERROR, msg)

    def _internal(self, where, exc):
        tb = traceback.extract_tb(exc.__traceback__)
        loc = f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        self._fail(f"{self._iface.model_name}: internal error in {where}: "
                   f"{type(exc).__name__}: {exc}{loc}")

    # ------------------------------------------------------------ life cycle
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = self._time = float(start_time)

    def enter_initialization_mode(self):
        pass

    def exit_initialization_mode(self):
        try:
            self._ensure_core()
            self._initialized = True
        except Exception as exc:  # never let an exception reach the binary
            self._internal("exitInitializationMode", exc)

    def terminate(self):
        pass

    def _ensure_core(self):
        if self._params_dirty:
            self._params_dirty = False
            self._build()

    def _build(self):
        """(Re)build the core from the parameters and reset its state to the initial one."""
        key = [self._values[i] for i in self._iface.parameter_vrs]
        params = {self._vars[i].name: v for i, v in zip(self._iface.parameter_vrs, key)}
        try:
            core = self.core_class(params)
        except ParameterError as exc:
            self._core = None
            self._param_error = f"{self._iface.model_name}: {exc}"
            self.log(ERROR, self._param_error)
            return
        self._param_error = None
        self._core = core
        self._core_key = key  # parameters the core was built from (it keeps no other state)
        self._x = core.initial_state()
        self._time = self._start_time
        self._refresh()

    def _refresh(self, u=None):
        """Recompute the outputs from the state and the current inputs (u, if given)."""
        self._stale = False
        if self._params_dirty:
            self._ensure_core()  # outputs may be asked for during initialization
        if self._core is None:
            return
        v = self._values
        try:
            y = self._core.outputs(self._time, self._x, self._inputs() if u is None else u)
        except ModelError as exc:
            self._fail(f"{self._iface.model_name}: {exc}")
            return
        except Exception as exc:
            self._internal("output evaluation", exc)
            return
        if not all_finite(y):
            bad = [self._vars[vr].name for vr, val in zip(self._out_vrs, y) if not math.isfinite(val)]
            self._fail(f"{self._iface.model_name}: outputs {', '.join(bad)} are not finite at "
                       f"t = {self._time:.6g} s; keeping the last finite values")
            return
        if self._out_slice is not None:
            v[self._out_slice[0]:self._out_slice[1]] = y
        else:
            for vr, val in zip(self._out_vrs, y):
                v[vr] = val

    def _inputs(self):
        v = self._values
        if self._in_slice is not None:
            return v[self._in_slice[0]:self._in_slice[1]]
        return [v[i] for i in self._in_vrs]

    # ------------------------------------------------------------ stepping
    def do_step(self, current_time, step_size):
        try:
            return self._do_step(current_time, step_size)
        except Exception as exc:
            self._internal("doStep", exc)
            return False

    def _do_step(self, t, h):
        name = self._iface.model_name
        if self._core is None or not self._initialized:
            self.log(ERROR, f"{name}: cannot step: "
                     + (self._param_error or "doStep called before exitInitializationMode"))
            return False
        if self._failed is not None:
            self.log(ERROR, f"{name}: cannot step: {self._failed}")
            return False
        if self._bad_inputs:
            for msg in self._bad_inputs.values():
                self.log(ERROR, msg)
            self._failed = next(iter(self._bad_inputs.values()))
            return False
        if not (h > 0.0 and math.isfinite(h)):
            self._fail(f"{name}: communication step size must be > 0 s, got {h!r} at t = {t:.6g} s")
            return False
        if abs(t - self._time) > 1e-9 * max(1.0, abs(t)):
            self._fail(f"{name}: doStep at t = {t!r} s but the FMU is at t = {self._time!r} s")
            return False
        u = self._inputs()
        try:
            x = self._core.step(t, h, self._x, u)
        except ModelError as exc:
            self._fail(f"{name}: {exc}")
            return False
        if not all_finite(x):
            self._fail(f"{name}: the state became non-finite in the step from t = {t:.6g} s "
                       f"(h = {h:g} s); keeping the last finite outputs")
            return False
        self._x = x
        self._time = t + h
        self._refresh(u)
        return self._failed is None

    # ------------------------------------------------------------ get / set
    def get_real(self, vrs):
        if self._stale:
            self._refresh()
        if vrs != self._get_vrs:  # a new list of value references: check it once
            if not self._by_type["Real"].issuperset(vrs):
                self._bad_refs("fmi2GetReal", vrs, "Real")
                return [0.0] * len(vrs)
            self._get_vrs = vrs
            self._getter = itemgetter(*vrs) if len(vrs) > 1 else None
        if self._getter is None:
            return [self._values[i] for i in vrs]
        return list(self._getter(self._values))

    def set_real(self, vrs, values):
        if vrs != self._set_vrs:  # a new list of value references: check it once
            if not self._input_set.issuperset(vrs):
                self._set_general("fmi2SetReal", vrs, values, "Real")
                return
            self._set_vrs = vrs
            self._set_whole = self._in_slice is not None and vrs == self._in_vrs
        # fast path: inputs only (every communication step)
        whole = self._set_whole
        s = sum(values)
        if s - s != 0.0:  # some value is inf or nan (or the sum overflowed)
            vrs, values = self._check_finite(vrs, values)
            whole = False
        v = self._values
        if whole:
            v[self._in_slice[0]:self._in_slice[1]] = values
        else:
            for i, val in zip(vrs, values):
                v[i] = val
        if self._bad_inputs:
            for i in vrs:
                if math.isfinite(v[i]):
                    self._bad_inputs.pop(i, None)
        if self._feedthrough:
            self._stale = True

    def _check_finite(self, vrs, values):
        """Record and log the non-finite values; return the (vrs, values) that are finite
        (a bad value is not stored: the input keeps its last good value)."""
        good_vrs, good = [], []
        for i, val in zip(vrs, values):
            if math.isfinite(val):
                good_vrs.append(i)
                good.append(val)
            else:
                self._bad_inputs[i] = (f"{self._iface.model_name}: input '{self._vars[i].name}' = "
                                       f"{val!r} is not finite (at t = {self._time:.6g} s)")
                self.log(ERROR, self._bad_inputs[i])
        return good_vrs, good

    def _set_general(self, fname, vrs, values, typ):
        name = self._iface.model_name
        if not self._by_type[typ].issuperset(vrs):
            self._bad_refs(fname, vrs, typ)
            return
        changed_params = False
        for i, val in zip(vrs, values):
            var = self._vars[i]
            if var.causality == "output":
                self._fail(f"{name}: {fname}: '{var.name}' is an output and cannot be set")
                return
            if var.causality == "parameter":
                if self._initialized:
                    self._fail(f"{name}: {fname}: parameter '{var.name}' is fixed and cannot be "
                               "changed after initialization")
                    return
                changed_params = True
            if typ == "Real" and not math.isfinite(val):
                if var.causality == "input":
                    self._check_finite([i], [val])
                else:
                    self._fail(f"{name}: parameter '{var.name}' = {val!r} is not finite")
                continue
            self._values[i] = val
            self._bad_inputs.pop(i, None)
        if changed_params:
            self._params_dirty = True
        self._stale = True

    def _bad_refs(self, fname, vrs, typ):
        n = len(self._vars)
        for i in vrs:
            if not 0 <= i < n:
                self._fail(f"{self._iface.model_name}: {fname}: unknown value reference {i}")
                return
            if self._vars[i].type != typ:
                self._fail(f"{self._iface.model_name}: {fname}: '{self._vars[i].name}' "
                           f"(value reference {i}) is of type {self._vars[i].type}, not {typ}")
                return

    def get_integer(self, vrs):
        if not self._by_type["Integer"].issuperset(vrs):
            self._bad_refs("fmi2GetInteger", vrs, "Integer")
            return [0] * len(vrs)
        return [int(self._values[i]) for i in vrs]

    def set_integer(self, vrs, values):
        self._set_general("fmi2SetInteger", vrs, [int(x) for x in values], "Integer")

    def get_boolean(self, vrs):
        if not self._by_type["Boolean"].issuperset(vrs):
            self._bad_refs("fmi2GetBoolean", vrs, "Boolean")
            return [False] * len(vrs)
        return [bool(self._values[i]) for i in vrs]

    def set_boolean(self, vrs, values):
        self._set_general("fmi2SetBoolean", vrs, [bool(x) for x in values], "Boolean")

    def get_string(self, vrs):
        if vrs:
            self._bad_refs("fmi2GetString", vrs, "String")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        if vrs:
            self._bad_refs("fmi2SetString", vrs, "String")

    # ------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        """A complete snapshot: replay from it is bit-identical (floats kept exactly)."""
        return {"values": list(self._values), "x": None if self._x is None else list(self._x),
                "time": self._time, "start_time": self._start_time, "stale": self._stale,
                "failed": self._failed, "initialized": self._initialized,
                "param_error": self._param_error,
                "bad_inputs": [[k, m] for k, m in self._bad_inputs.items()],
                "core": self._core is not None}

    def _set_fmu_state(self, state):
        try:
            self._values = list(state["values"])
            self._time = state["time"]
            self._start_time = state["start_time"]
            self._failed = state["failed"]
            self._initialized = state["initialized"]
            self._param_error = state["param_error"]
            self._params_dirty = False
            self._bad_inputs = {int(k): m for k, m in state["bad_inputs"]}
            if state["core"]:
                key = [self._values[i] for i in self._iface.parameter_vrs]
                if self._core is None or key != self._core_key:  # the core is immutable
                    params = {self._vars[i].name: v for i, v in zip(self._iface.parameter_vrs, key)}
                    self._core = self.core_class(params)
                    self._core_key = key
                self._x = list(state["x"])
            else:
                self._core, self._x = None, None
            self._stale = state["stale"]
        except Exception as exc:
            self._internal("setFMUstate", exc)


def _contiguous(vrs):
    """(first, last + 1) if vrs is a run of consecutive value references, else None."""
    if vrs and list(vrs) == list(range(vrs[0], vrs[0] + len(vrs))):
        return (vrs[0], vrs[0] + len(vrs))
    return None


def all_finite(values):
    s = sum(values)
    if s - s == 0.0:
        return True
    return all(math.isfinite(a) for a in values)
