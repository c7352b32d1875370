"""One Model Exchange instance through fmpy's raw FMI functions (FMI 2.0 or 3.0), as the
coupled ME master (:mod:`fltrack.master.model_exchange`) and an ME FMU stepped by the
co-simulation master (``MeCsInstance``) call it.

It keeps the instance's state of the standard's state machine (``mode``: "instantiated",
"init", "event", "ct") and calls only what that state allows (FMI 2.0 section 3.2.3, FMI 3.0
section 3.2):

* fmi2SetupExperiment and parameters / unconnected inputs after instantiation; start, stop
  and tolerance with fmi3EnterInitializationMode (FMI 3 has no setup call);
* fmi3SetTime only in Event Mode or Continuous-Time Mode (not in Initialization Mode; after
  fmi3ExitInitializationMode the FMU is in Event Mode);
* an input of variability "discrete" is set only in Initialization Mode and Event Mode: in
  Continuous-Time Mode only the continuous inputs are set, and :meth:`discrete_pending` says
  whether a discrete input's new value waits for the next Event Mode (the masters then enter
  it: ``MeEngine.advance``, ``MeCsInstance.do_step``);
* fmi2/fmi3SetContinuousStates only in Continuous-Time Mode;
* fmi2/fmi3Terminate only in Event or Continuous-Time Mode (else the instance is only freed).
"""
import ctypes
from pathlib import Path

import numpy as np

from . import typed_io
from .errors import MasterError
from .fmi_log import FMI_ERROR, STATUS
from .instances import fmi3_set, load_fmu
from .jacobian import Partials, central_step, forward_step


class MeInstance:
    """One ME instance through fmpy's raw FMI functions (FMI 2.0 or 3.0)."""

    def __init__(self, name, path, info, unzipdir, logger):
        self.name, self.path, self.info, self.logger = name, path, info, logger
        self.v3 = info.fmi_version.startswith("3")
        kw = dict(guid=info.guid, unzipDirectory=unzipdir, modelIdentifier=info.me_model_identifier,
                  instanceName=name)
        if self.v3:
            from fmpy.fmi3 import FMU3Model
            self.fmu = load_fmu(FMU3Model, **kw)
        else:
            from fmpy.fmi2 import FMU2Model
            self.fmu = load_fmu(FMU2Model, **kw)
        self.f = self.fmu._functions
        self.c = None
        self.t = None
        self.mode = None            # the state machine's state (module docstring)
        #: pythonfmu3 0.3.4 drops fmi3EnterInitializationMode's startTime (docs/fmi3.md,
        #: defect 5): its FMUs get fmi3SetTime in Initialization Mode too, which it allows
        self._time_in_init = self.v3 and "pythonfmu3" in (info.generation_tool or "").lower()

    # --------------------------------------------------------------- status checks
    def check(self, status, fname, t=None, variable=None):
        """Raise on an error status, or on an error the FMU logged (during fname or the
        calls before it: pythonfmu3's ME calls log errors but return OK)."""
        if status >= FMI_ERROR or self.logger.errors_of(self.name):
            when = f" at t = {t:.6g} s" if t is not None else ""
            what = (f"{fname} returned {STATUS[status] if 0 <= status < 6 else status}"
                    if status >= FMI_ERROR else f"reported an error (by {fname})")
            raise MasterError(f"component '{self.name}' ({Path(self.path).name}): {what}{when}",
                              component=self.name, variable=variable, time=t,
                              log=self.logger.messages(self.name))

    # --------------------------------------------------------------- set up
    def instantiate(self):
        uri_dir = Path(self.fmu.unzipDirectory, "resources")
        if self.v3:
            self._log3 = self.logger.fmi3_callback(self.name)
            from fmpy.fmi3 import fmi3InstanceEnvironment
            self.c = self.f["fmi3InstantiateModelExchange"](
                self.name.encode(), self.info.guid.encode(), (str(uri_dir) + "/").encode(),
                False, True, fmi3InstanceEnvironment(), self._log3.callback)
        else:
            from fmpy.fmi2 import fmi2ModelExchange
            self.logger.ensure()
            self.c = self.f["fmi2Instantiate"](self.name.encode(), fmi2ModelExchange,
                                               self.info.guid.encode(), uri_dir.as_uri().encode(),
                                               ctypes.byref(self.logger.callbacks), 0, 1)
        if not self.c:
            raise MasterError(f"component '{self.name}': instantiating {self.path} for model "
                              "exchange failed", component=self.name,
                              log=self.logger.messages(self.name))
        self.fmu.component = self.c
        self.mode = "instantiated"

    def set_values(self, values, when=None):
        """values: {variable: value} set by name (parameters, unconnected inputs), each by
        the variable's own type (an integer literal for a Real is a float); an FMI 3
        array's elements with one call for the whole array (typed_io.array_values)."""
        self._given = {**getattr(self, "_given", {}), **values}
        if self.v3:
            values, arrays = typed_io.array_values(self.info, values)
            for arr, full in arrays:
                st, fname = typed_io.fmi3_set_array(self.f, self.c, arr, full)
                self.check(st, f"{fname}('{arr.name}')", when, arr.name)
        for var, value in values.items():
            v = self.info.variables[var]
            if self.v3:
                st, fname = fmi3_set(self.f, self.c, v, value)
                if st is None:
                    raise MasterError(f"'{self.name}.{var}': {fname} is not supported",
                                      component=self.name, variable=var)
                self.check(st, f"{fname}('{var}')", when, var)
                continue
            vr = (ctypes.c_uint32 * 1)(v.vr)
            if v.type == "Real":
                fname, args = "fmi2SetReal", (vr, 1, (ctypes.c_double * 1)(float(value)))
            elif v.type in ("Integer", "Enumeration"):
                fname, args = "fmi2SetInteger", (vr, 1, (ctypes.c_int32 * 1)(int(value)))
            elif v.type == "Boolean":
                fname, args = "fmi2SetBoolean", (vr, 1, (ctypes.c_int * 1)(bool(value)))
            else:
                raise MasterError(f"'{self.name}.{var}': type {v.type} is not supported",
                                  component=self.name, variable=var)
            self.check(self.f[fname](self.c, *args), f"{fname}('{var}')", when, var)

    def enter_init(self, start, stop, rtol):
        if self.v3:
            st = self.f["fmi3EnterInitializationMode"](self.c, True, rtol, start, True, stop)
            self.check(st, "fmi3EnterInitializationMode", start)
            if self._time_in_init:
                self.check(self.f["fmi3SetTime"](self.c, start), "fmi3SetTime", start)
        else:
            self.check(self.f["fmi2SetupExperiment"](self.c, 1, rtol, start, 1, stop),
                       "fmi2SetupExperiment", start)
            self.check(self.f["fmi2EnterInitializationMode"](self.c),
                       "fmi2EnterInitializationMode", start)
        self.t = start
        self.mode = "init"

    def exit_init(self):
        """fmi2/fmi3ExitInitializationMode: the FMU is in Event Mode (FMI 2.0 and 3.0 ME)."""
        fname = "fmi3ExitInitializationMode" if self.v3 else "fmi2ExitInitializationMode"
        self.check(self.f[fname](self.c), fname, self.t)
        self.mode = "event"

    def configure(self, inputs, outputs):
        """Value references of the connected inputs and the read outputs, once."""
        v = self.info.variables
        self.n_in, self.n_out = len(inputs), len(outputs)
        self.vr_in = (ctypes.c_uint32 * max(1, self.n_in))(*[v[n].vr for n in inputs])
        self.vr_out = (ctypes.c_uint32 * max(1, self.n_out))(*[v[n].vr for n in outputs])
        self.u = (ctypes.c_double * max(1, self.n_in))()
        self.y = (ctypes.c_double * max(1, self.n_out))()
        # inputs of variability "discrete": set in Initialization and Event Mode only; in
        # Continuous-Time Mode the continuous ones alone (self._set_cont), the discrete
        # values last set kept in self._held
        self.discrete = [k for k, n in enumerate(inputs) if v[n].variability == "discrete"]
        self._cont = [k for k in range(self.n_in) if k not in self.discrete]
        self._held = [None] * len(self.discrete)
        self._vr_cont = (ctypes.c_uint32 * max(1, len(self._cont)))(*[v[inputs[k]].vr
                                                                      for k in self._cont])
        self._u_cont = (ctypes.c_double * max(1, len(self._cont)))()
        if self.v3:
            n = ctypes.c_size_t()
            self.check(self.f["fmi3GetNumberOfContinuousStates"](self.c, ctypes.byref(n)),
                       "fmi3GetNumberOfContinuousStates")
            self.nx = n.value
            self.check(self.f["fmi3GetNumberOfEventIndicators"](self.c, ctypes.byref(n)),
                       "fmi3GetNumberOfEventIndicators")
            self.nz = n.value
        else:
            self.nx, self.nz = self.info.n_states, self.info.n_event_indicators
        self._dd = None             # the directional-derivative buffers, made on first use
        self.zbuf = (ctypes.c_double * max(1, self.nz))()
        self.zview = np.frombuffer(self.zbuf, dtype=np.float64)[:self.nz]
        self.xbuf = (ctypes.c_double * max(1, self.nx))()
        self.dxbuf = (ctypes.c_double * max(1, self.nx))()
        self.xview = np.frombuffer(self.xbuf, dtype=np.float64)[:self.nx]
        self.dxview = np.frombuffer(self.dxbuf, dtype=np.float64)[:self.nx]
        if self.v3:
            f = self.f
            c = self.c
            self._set_in = lambda: f["fmi3SetFloat64"](c, self.vr_in, self.n_in, self.u, self.n_in)
            nc = len(self._cont)
            self._set_cont = lambda: f["fmi3SetFloat64"](c, self._vr_cont, nc, self._u_cont, nc)
            self._get_out = lambda: f["fmi3GetFloat64"](c, self.vr_out, self.n_out, self.y, self.n_out)
            self._set_x = lambda: f["fmi3SetContinuousStates"](c, self.xbuf, self.nx)
            self._get_dx = lambda: f["fmi3GetContinuousStateDerivatives"](c, self.dxbuf, self.nx)
            self._set_t = lambda t: f["fmi3SetTime"](c, t)
            self._get_z = lambda: f["fmi3GetEventIndicators"](c, self.zbuf, self.nz)
            self._names = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3SetContinuousStates",
                           "fmi3GetContinuousStateDerivatives", "fmi3SetTime",
                           "fmi3GetEventIndicators")
        else:
            f = self.f
            c = self.c
            self._set_in = lambda: f["fmi2SetReal"](c, self.vr_in, self.n_in, self.u)
            nc = len(self._cont)
            self._set_cont = lambda: f["fmi2SetReal"](c, self._vr_cont, nc, self._u_cont)
            self._get_out = lambda: f["fmi2GetReal"](c, self.vr_out, self.n_out, self.y)
            self._set_x = lambda: f["fmi2SetContinuousStates"](c, self.xbuf, self.nx)
            self._get_dx = lambda: f["fmi2GetDerivatives"](c, self.dxbuf, self.nx)
            self._set_t = lambda t: f["fmi2SetTime"](c, t)
            self._get_z = lambda: f["fmi2GetEventIndicators"](c, self.zbuf, self.nz)
            self._names = ("fmi2SetReal", "fmi2GetReal", "fmi2SetContinuousStates",
                           "fmi2GetDerivatives", "fmi2SetTime", "fmi2GetEventIndicators")
        self._typed = self._attach_typed(inputs, outputs)

    def _attach_typed(self, inputs, outputs):
        """Typed reads and writes (typed_io) where the read outputs or the connected inputs
        are not all scalar Real: get_outputs then returns the typed values (self.y holds
        them as doubles for the exchange), the inputs are set by their types, an array
        whole.  True if either applies."""
        def check(st, fname, t):
            self.check(st, fname, t)
        typed = False
        if not typed_io.is_plain(self.info, outputs, self.v3):
            reader = typed_io.Reader(self.f, self.c, self.info, outputs, self.v3, check)
            y, last = self.y, [[]]

            def get_out():
                last[0] = reader.read(self.t)
                for k, x in enumerate(last[0]):
                    y[k] = x
                return 0
            self._get_out = get_out
            self._typed_values = last
            typed = True
        if not typed_io.is_plain(self.info, inputs, self.v3):
            given = getattr(self, "_given", None)
            writer = typed_io.Writer(self.f, self.c, self.info, inputs, self.v3, check, given)
            cont = [inputs[k] for k in self._cont]
            writer_cont = typed_io.Writer(self.f, self.c, self.info, cont, self.v3, check, given)
            u, uc, n = self.u, self._u_cont, self.n_in

            def set_in():
                writer.write(u[:n], self.t)
                return 0

            def set_cont():
                writer_cont.write(uc[:len(cont)], self.t)
                return 0
            self._set_in, self._set_cont = set_in, set_cont
            typed = True
        return typed

    def update_discrete(self):
        """One fmi3UpdateDiscreteStates / fmi2NewDiscreteStates call:
        (another update needed, terminate, next time event or None)."""
        if self.v3:
            flags = [ctypes.c_bool() for _ in range(5)]
            nxt = ctypes.c_double()
            st = self.f["fmi3UpdateDiscreteStates"](self.c, *[ctypes.byref(b) for b in flags],
                                                    ctypes.byref(nxt))
            self.check(st, "fmi3UpdateDiscreteStates", self.t)
            need, term, _, _, defined = (b.value for b in flags)
            t_next = nxt.value
        else:
            from fmpy.fmi2 import fmi2EventInfo
            info = fmi2EventInfo()
            st = self.f["fmi2NewDiscreteStates"](self.c, ctypes.byref(info))
            self.check(st, "fmi2NewDiscreteStates", self.t)
            need, term = info.newDiscreteStatesNeeded, info.terminateSimulation
            defined, t_next = info.nextEventTimeDefined, info.nextEventTime
        if term and self.logger.errors_of(self.name):  # pythonfmu3 ME: how an error surfaces
            self.check(0, "fmi3UpdateDiscreteStates" if self.v3 else "fmi2NewDiscreteStates",
                       self.t)
        return bool(need), bool(term), (float(t_next) if defined else None)

    def enter_continuous(self):
        fname = "fmi3EnterContinuousTimeMode" if self.v3 else "fmi2EnterContinuousTimeMode"
        self.check(self.f[fname](self.c), fname, self.t)
        self.mode = "ct"

    def enter_event(self):
        fname = "fmi3EnterEventMode" if self.v3 else "fmi2EnterEventMode"
        self.check(self.f[fname](self.c), fname, self.t)
        self.mode = "event"


    def states(self):
        if not self.nx:   # not called without states (the Reference-FMUs refuse it: error)
            return self.xview.copy()
        fname = "fmi3GetContinuousStates" if self.v3 else "fmi2GetContinuousStates"
        self.check(self.f[fname](self.c, self.xbuf, self.nx), fname, self.t)
        return self.xview.copy()

    # --------------------------------------------------------------- evaluation
    def set_time_states(self, t, x):
        self.t = t
        st = self._set_t(t)
        if st:
            self.check(st, self._names[4], t)
        if self.nx:
            self.xview[:] = x
            st = self._set_x()
            if st:
                self.check(st, self._names[2], t)

    def set_inputs(self, t):
        """Set the input buffer u: all of it, except in Continuous-Time Mode where the
        discrete inputs wait for the next Event Mode (:meth:`discrete_pending`)."""
        if not self.n_in:
            return
        if self.discrete and self.mode == "ct":
            if not self._cont:
                return
            u, uc = self.u, self._u_cont
            for j, k in enumerate(self._cont):
                uc[j] = u[k]
            st = self._set_cont()
        else:
            st = self._set_in()
            if self.discrete:
                self._held = [self.u[k] for k in self.discrete]
        if st:
            self.check(st, self._names[0], t)

    def discrete_pending(self) -> bool:
        """A discrete input's value in u differs from the one last set (it waits for Event
        Mode); a NaN is not a change."""
        u = self.u
        return any(u[k] != h and u[k] == u[k] for k, h in zip(self.discrete, self._held))

    def get_outputs(self, t):
        if self.n_out:
            st = self._get_out()
            if st:
                self.check(st, self._names[1], t)
        if self.logger.errors and self.logger.errors_of(self.name):
            self.check(0, self._names[1], t)
        if self._typed and self.n_out and hasattr(self, "_typed_values"):
            return self._typed_values[0]
        return self.y

    def derivatives(self, t):
        if not self.nx:
            return self.dxview
        st = self._get_dx()
        if st:
            self.check(st, self._names[3], t)
        return self.dxview

    def indicators(self, t):
        """The event indicators z at the time and states set (continuous-time mode)."""
        st = self._get_z()
        if st:
            self.check(st, self._names[5], t)
        if self.logger.errors and self.logger.errors_of(self.name):
            self.check(0, self._names[5], t)
        return self.zview

    def non_finite(self, t):
        """Non-finite derivatives: pythonfmu3's ME calls cannot return an error status, so
        an error is logged and the derivatives come back NaN."""
        self.check(FMI_ERROR if not self.logger.errors_of(self.name) else 0,
                   f"{self._names[3]} (non-finite derivatives)", t)

    # --------------------------------------------------------------- partial derivatives
    @property
    def provides_derivatives(self):
        """The model description says providesDirectionalDerivative(s) for ME."""
        return (bool(self.info.me_directional_derivatives) and not self._typed
                and len(self.info.derivative_vrs) == self.nx)

    def partials(self, t, exact=True, inputs=True, stats=None, central=True):
        """This component's Partials at the time, states and inputs set (jacobian.py):
        from fmi2/fmi3GetDirectionalDerivative if exact and the FMU provides them, else by
        differences of this component alone (central, or forward with central=False: half
        the evaluations, enough for a solver's Newton iteration; states and inputs restored
        after).  inputs=False: no input columns (inputs held constant)."""
        n_in = self.n_in if inputs else 0
        if exact and self.provides_derivatives:
            cols = self._directional(t, n_in)
            if stats is not None:
                stats.directional_calls += self.nx + n_in
        else:
            cols = self._differences(t, n_in, central)
            if stats is not None:
                stats.fd_evaluations += (2 if central else 1) * (self.nx + n_in) + (not central)
        nx = self.nx
        return Partials(cols[:nx, :nx], cols[:nx, nx:], cols[nx:, :nx], cols[nx:, nx:])

    def _directional(self, t, n_in):
        """[d(der, outputs)/d(states, inputs)] column by column: one call per known."""
        if self._dd is None:
            unknowns = list(self.info.derivative_vrs) + list(self.vr_out[:self.n_out])
            knowns = list(self.info.state_vrs) + list(self.vr_in[:self.n_in])
            if -1 in knowns:
                raise MasterError(f"component '{self.name}': a state of the model description "
                                  "has no variable (ModelStructure/Derivatives)",
                                  component=self.name)
            U = ctypes.c_uint32 * len(unknowns)
            self._dd = (U(*unknowns), len(unknowns), knowns, (ctypes.c_uint32 * 1)(),
                        (ctypes.c_double * 1)(1.0), (ctypes.c_double * max(1, len(unknowns)))())
        unk, n_unk, knowns, known, seed, out = self._dd
        fname = "fmi3GetDirectionalDerivative" if self.v3 else "fmi2GetDirectionalDerivative"
        fn = self.f[fname]
        cols = np.empty((n_unk, self.nx + n_in))
        view = np.frombuffer(out, dtype=np.float64)[:n_unk]
        for j in range(self.nx + n_in):
            known[0] = knowns[j]
            st = (fn(self.c, unk, n_unk, known, 1, seed, 1, out, n_unk) if self.v3
                  else fn(self.c, unk, n_unk, known, 1, seed, out))
            if st:
                self.check(st, fname, t)
            cols[:, j] = view
        if self.logger.errors and self.logger.errors_of(self.name):
            self.check(0, fname, t)
        return cols

    def _differences(self, t, n_in, central=True):
        """The same columns by differences of this component's derivatives and outputs:
        central (jacobian.central_step) or forward (jacobian.forward_step); its states and
        inputs are restored after."""
        x0 = self.xview.copy()
        u0 = list(self.u[:self.n_in])
        cols = np.empty((self.nx + self.n_out, self.nx + n_in))
        step = central_step if central else forward_step

        def value():
            return np.concatenate([self.derivatives(t), np.asarray(self.get_outputs(t)[:self.n_out])])

        try:
            base = None if central else value()
            for j in range(self.nx):
                h = step(x0[j])
                x = x0.copy()
                x[j] = x0[j] + h
                self.set_time_states(t, x)
                plus = value()
                if central:
                    x[j] = x0[j] - h
                    self.set_time_states(t, x)
                    cols[:, j] = (plus - value()) / (2.0 * h)
                else:
                    cols[:, j] = (plus - base) / h
            self.set_time_states(t, x0)
            for k in range(n_in):
                h = step(u0[k])
                self.u[k] = u0[k] + h
                self.set_inputs(t)
                plus = value()
                if central:
                    self.u[k] = u0[k] - h
                    self.set_inputs(t)
                    cols[:, self.nx + k] = (plus - value()) / (2.0 * h)
                else:
                    cols[:, self.nx + k] = (plus - base) / h
                self.u[k] = u0[k]
        finally:
            self.u[:self.n_in] = u0
            if self.n_in:
                self.set_inputs(t)
            self.set_time_states(t, x0)
        if not np.isfinite(cols).all():
            raise MasterError(f"component '{self.name}': the finite-difference Jacobian is not "
                              f"finite at t = {t:.6g} s", component=self.name, time=t)
        return cols

    def completed_step(self, t):
        enter, term = (ctypes.c_bool(), ctypes.c_bool()) if self.v3 else (ctypes.c_int(), ctypes.c_int())
        fname = "fmi3CompletedIntegratorStep" if self.v3 else "fmi2CompletedIntegratorStep"
        st = self.f[fname](self.c, True, ctypes.byref(enter), ctypes.byref(term))
        self.check(st, fname, t)
        return bool(enter.value), bool(term.value)

    def close(self):
        if self.c:
            fname = "fmi3Terminate" if self.v3 else "fmi2Terminate"
            try:
                if self.mode in ("event", "ct"):   # not allowed in the other states
                    self.f[fname](self.c)
                self.f["fmi3FreeInstance" if self.v3 else "fmi2FreeInstance"](self.c)
            except Exception:  # pragma: no cover - closing after an error
                pass
            self.c = None
            self.mode = None
