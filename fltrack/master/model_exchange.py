"""The coupled Model Exchange master: the ME FMUs of an SSP system integrated together by
one scipy solver.  fmpy simulates one ME FMU at a time; this integrates several, connected.

Each component's continuous states are stacked into one vector X.  At every right-hand-side
evaluation f(t, X) the master sets the time and each component's states, then resolves the
connections in feedthrough order -- a component's inputs are set from outputs already read
at (t, X) before its own outputs are read -- and finally collects the state derivatives.
So the coupling is exact at every evaluation and the only error is the solver's: this is
the model-exchange reference a co-simulation is verified against (``fltrack verify``).

Calling sequence per instance (FMI 2.0 and FMI 3.0 ME; mixed systems are fine):
instantiate -> parameters and unconnected inputs -> enter initialization mode (start,
stop, tolerance) -> connected inputs in feedthrough order -> exit initialization mode ->
event iteration -> continuous-time mode -> states.  While integrating, after every accepted
solver step: outputs at the output times inside the step (dense output, before the step is
reported), then ``completedIntegratorStep`` at the step's end.  Events: a time event
announced by the event iteration stops the solver there; a step event requested by
completedIntegratorStep, or a time event reached, puts every instance in event mode, runs
the event iteration and restarts the solver from the (possibly changed) states.  The event
iteration is the system's: in feedthrough order each instance's connected inputs are set
from outputs already updated at this instant, then ``fmi3UpdateDiscreteStates`` /
``fmi2NewDiscreteStates``, then its outputs are read; rounds repeat until no instance needs
another update and no input set at the end of a round (no feedthrough, source later in the
order) changed.  A next time event not after the current time is refused.  State events:
after every accepted step the event indicators are read at its end; if the domain of one
(z > 0, FMI 2 and 3) changed, the first time it changed in the step is located by
bisection on the solver's dense output (to 1e-12 relative), the rows and the step are cut
there (just after the crossing) and the event is handled as above.  100 state events in a
row each within 1e-9 s of the last stop the run (Zeno behaviour) naming the component.
(system_tests/test_me_events.py tests all of this with C fixture FMUs: a ticker with time
and step events, a bouncing ball with an event indicator, in FMI 2.0 and 3.0.)

Checks before anything is loaded are the co-simulation master's (``wiring.check_coupling``): names,
causality, types, units by definition (converted where the factor or offset differ),
inputs driven twice, parameters.  An algebraic loop is solved at every right-hand side by
the exchange step's iteration (:class:`fltrack.master.exchange.LoopSolver`).  Every FMI status is checked; an
error stops the run with the component, the function, the time and the FMU's log, and the
results so far stay in the CSV.
"""
import math
import time as _time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MasterError, Terminated
from .exchange import ExchangePlan, LoopOptions
from .experiment import MeExperiment, Progress, Result
from .fmi_log import FmiLogger
from .interrupts import check as check_interrupt
from .interrupts import deferred
from .jacobian import JacobianStats, assemble, check_jacobian
from .me_instance import MeInstance
from .rows import Divergence, RowWriter
from .system import model_infos, read_with_parameters, remove_unpacked, unpack
from .wiring import check_coupling, default_record


class MeEngine:
    """Model Exchange instances integrated together by one scipy solver, with events: what
    the coupled ME master and an ME FMU wrapped for co-simulation (:class:`MeCsInstance`)
    share.  A subclass sets _insts (MeInstance, in feedthrough order), _plan (their
    ExchangePlan), _ins (their input buffers), _zinsts, _slices and logger, and calls
    _reset_engine()."""

    def _reset_engine(self):
        self.nfev = 0
        self.steps = 0
        self.njev = 0                # Jacobians the solvers asked for (theirs or ours)
        self.nlu = 0                 # LU decompositions the solvers made
        self.jac_stats = JacobianStats()
        self.events = {"time": 0, "step": 0, "state": 0, "input": 0}
        self._close_events, self._t_last_state = 0, None
        self.t_reached = None        # the time of the last accepted step (or event)

    def _events(self, t):
        """The event iteration of the whole system at time t (every instance in event
        mode): in feedthrough order, each component's connected inputs are set
        from outputs already updated at this instant, its discrete states are updated, and
        its outputs read; an input whose source comes later in the order (no feedthrough)
        is set at the end of the round.  Rounds repeat while a component needs another update
        or such an input changed.  Returns the earliest next time event announced, or None."""
        state = {}

        def update(inst):
            need, term, t_next = inst.update_discrete()
            state["need"] |= need
            if term and state["term"] is None:
                state["term"] = inst
            if t_next is not None and (state["next"] is None or t_next < state["next"]):
                state["next"], state["by"] = t_next, inst.name

        late = [(inst, [k for k, _, _ in links])
                for inst, links in zip(self._insts, self._plan.late) if links]

        def late_inputs():
            return [[inst.u[k] for k in ks] for inst, ks in late]

        for _ in range(1000):
            state.update(need=False, term=None, next=None)
            for inst in self._insts:
                inst.t = t
            before = late_inputs()
            self._exchange(t, None, update)
            # (a NaN is not a change to iterate on)
            late_changed = any(a != b and b == b for old, new in zip(before, late_inputs())
                               for a, b in zip(old, new))
            if state["term"] is not None:
                raise _terminated(state["term"], t, "terminateSimulation from "
                                  + ("fmi3UpdateDiscreteStates" if state["term"].v3
                                     else "fmi2NewDiscreteStates"))
            if not (state["need"] or late_changed):
                t_next = state["next"]
                if t_next is not None and t_next <= t:
                    who = state["by"]
                    raise MasterError(f"component '{who}' announced a time event at t = "
                                      f"{t_next:.9g} s, not after the current time {t:.9g} s",
                                      component=who, time=t,
                                      log=self.logger.messages(who))
                return t_next
        raise MasterError(f"the event iteration did not converge in 1000 rounds at t = {t:.6g} s",
                          time=t)

    def _exchange(self, t, X, update=None):
        """Set (t, X) (unless X is None) and pass outputs to inputs in feedthrough order (the
        exchange step); update(instance), if given, runs after an instance's early inputs
        are set and before its outputs are read (the event iteration)."""
        insts = self._insts
        if X is not None:
            for inst, sl in zip(insts, self._slices):
                inst.set_time_states(t, X[sl])
        return self._plan.resolve(self._ins, lambda i: insts[i].get_outputs(t),
                                  lambda i: insts[i].set_inputs(t),
                                  None if update is None else lambda i: update(insts[i]), t)

    def rhs(self, t, X):
        self.nfev += 1
        self._exchange(t, X)
        out = np.empty(len(X))
        for inst, s in zip(self._insts, self._slices):
            out[s] = inst.derivatives(t)
        if not np.isfinite(out).all():
            for inst, s in zip(self._insts, self._slices):
                if not np.isfinite(out[s]).all():
                    inst.non_finite(t)
        return out

    def jacobian(self, t, X, mode="fmu", central=True):
        """dF/dX at (t, X) by the chain rule through the connections (jacobian.py): each
        component's partial derivatives exact where it provides directional derivatives
        (mode "fmu"), or by its own differences ("component-fd" or where not; central,
        or forward with central=False, what the solvers get)."""
        self._exchange(t, X)
        exact = mode == "fmu"
        parts = [inst.partials(t, exact, bool(links), self.jac_stats, central)
                 for inst, links in zip(self._insts, self._plan.links)]
        self.jac_stats.evaluations += 1
        return assemble(self._plan, parts, t)

    def _jac_checked(self, mode):
        def jac(t, X):
            try:
                return self.jacobian(t, X, mode, central=False)
            except MasterError:
                raise
            except Exception as exc:  # pragma: no cover - a bug here, not in an FMU
                raise MasterError(f"internal error forming the Jacobian at t = {t:.6g} s: "
                                  f"{type(exc).__name__}: {exc}", time=t) from None
        return jac

    def solver_stats(self):
        """What the solvers did: Jacobians, LU decompositions, the Jacobian counts."""
        return {"njev": self.njev, "nlu": self.nlu, **{f"jacobian_{k}": v for k, v in
                                                       self.jac_stats.as_dict().items()}}

    def _domains(self, t, X):
        """(z > 0) of every event indicator at (t, X), in instance order; FMI 2 and 3: an
        event is a change of this domain (z > 0 to z <= 0 or back)."""
        self._exchange(t, X)
        return np.concatenate([inst.indicators(t) > 0.0 for inst in self._zinsts])

    def _changed_by(self, before, after):
        """Names of the instances whose indicator domains differ."""
        names, n = [], 0
        for inst in self._zinsts:
            if (before[n:n + inst.nz] != after[n:n + inst.nz]).any():
                names.append(inst.name)
            n += inst.nz
        return names

    def _locate(self, a, b, x_b, dense, dom_a):
        """The state event in (a, b]: bisection on the solver's dense output for the first
        time at which an indicator domain differs from dom_a, to 1e-12 relative.  Returns
        (t, x, domains) there (just after the crossing: the domain has changed)."""
        tol = 1e-12 * max(1.0, abs(b))
        lo, hi, x_hi, dom_hi = a, b, x_b, None
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if hi - lo <= tol or not lo < mid < hi:
                break
            x_mid = dense(mid)
            dom = self._domains(mid, x_mid)
            if (dom != dom_a).any():
                hi, x_hi, dom_hi = mid, x_mid, dom
            else:
                lo = mid
        if dom_hi is None:
            dom_hi = self._domains(hi, x_hi)
        return hi, x_hi, dom_hi

    def advance(self, t: float, x, t_event: float | None, t_stop: float, ex, on_step=None):
        """Integrate from (t, x) to t_stop with one solver (ex: method, rtol, atol,
        max_step), handling time, step and state events on the way; on_step(t_old, t_new,
        x_new, dense), if given, runs after every accepted step (dense() returns the
        solver's interpolant on the step).  Returns (t, x, next time event)."""
        from scipy import integrate
        solver_cls = getattr(integrate, ex.method)
        mode = check_jacobian(getattr(ex, "jacobian", "auto"), ex.method)
        extra = {} if mode is None else {"jac": None if mode == "fd" else self._jac_checked(mode)}
        dom = self._domains(t, x) if self._zinsts else None
        tol_stop = 1e-12 * max(1.0, abs(t_stop))
        while t < t_stop - tol_stop:
            t_end = t_stop if t_event is None else min(t_stop, t_event)
            solver = solver_cls(self._rhs_checked, t, x, t_end, rtol=ex.rtol, atol=ex.atol,
                                max_step=ex.max_step, **extra)
            step_event = state_event = input_event = False
            njev, nlu = self.njev, self.nlu
            while solver.status == "running":
                msg = solver.step()
                self.njev, self.nlu = njev + int(solver.njev), nlu + int(solver.nlu)
                if solver.status == "failed":
                    raise MasterError(f"{ex.method} failed at t = {solver.t:.6g} s: {msg}",
                                      time=solver.t)
                self.steps += 1
                t_new, x_new, t_old = solver.t, solver.y, solver.t_old
                dense = None
                if dom is not None:
                    dom_new = self._domains(t_new, x_new)
                    if (dom_new != dom).any():   # a state event in (t_old, t_new]
                        dense = solver.dense_output()
                        t_new, x_new, dom_new = self._locate(t_old, t_new, x_new, dense, dom)
                        state_event = True
                        changed = self._changed_by(dom, dom_new)
                if on_step is not None:
                    on_step(t_old, t_new, x_new,
                            (lambda d=dense: d) if dense is not None else solver.dense_output)
                self._exchange(t_new, x_new)
                t, x = t_new, np.array(x_new, dtype=float)
                self.t_reached = t
                for inst in self._insts:
                    enter, term = inst.completed_step(t)
                    if term:
                        raise _terminated(inst, t, "terminateSimulation from "
                                          + ("fmi3" if inst.v3 else "fmi2")
                                          + "CompletedIntegratorStep")
                    step_event |= enter
                # a discrete input's source changed: it is set in Event Mode only
                input_event = any(inst.discrete_pending() for inst in self._dinsts)
                if step_event or state_event or input_event:
                    break
            time_event = t_event is not None and t >= t_event
            if step_event or state_event or time_event or input_event:
                self.events["step"] += step_event
                self.events["time"] += time_event
                self.events["input"] += input_event
                if state_event:
                    self.events["state"] += 1
                    near = 1e-9 * max(1.0, abs(t))
                    close = self._t_last_state is not None and t - self._t_last_state <= near
                    self._close_events = self._close_events + 1 if close else 0
                    self._t_last_state = t
                    if self._close_events >= 100:
                        raise MasterError(
                            f"state events accumulate at t = {t:.9g} s (100 in a row, "
                            f"each within {near:.1e} s of the last; Zeno behaviour?), the last "
                            f"from component(s) {', '.join(map(repr, changed))}",
                            component=changed[0], time=t)
                for inst in self._insts:
                    inst.enter_event()
                t_event = self._events(t)
                for inst in self._insts:
                    inst.enter_continuous()
                x = np.concatenate([inst.states() for inst in self._insts])
                if dom is not None:
                    dom = self._domains(t, x)
        return t, x, t_event

    def _rhs_checked(self, t, X):
        try:
            return self.rhs(t, X)
        except MasterError:
            raise
        except Exception as exc:  # pragma: no cover - a bug here, not in an FMU
            raise MasterError(f"internal error evaluating the coupled ODE at t = {t:.6g} s: "
                              f"{type(exc).__name__}: {exc}", time=t) from None



class ModelExchange(MeEngine):
    """A checked system of ME FMUs, ready to integrate (see the module docstring)."""

    def __init__(self, system, parameter_sets: Iterable[dict] = (), record: Iterable[str] = (),
                 echo_log: bool = False, record_defaults: bool = True,
                 no_feedthrough: Iterable[str] = (), loop_options: LoopOptions | None = None,
                 allow_external=False):
        t0 = _time.perf_counter()
        self.system, params = read_with_parameters(system, parameter_sets, allow_external)
        self.infos = model_infos(self.system)
        for comp in self.system.components:
            info = self.infos[comp.name]
            if not info.can_me:
                raise MasterError(f"component '{comp.name}': {comp.path} has no Model Exchange "
                                  "interface (the coupled ME master integrates ME FMUs only; "
                                  "fltrack's FMI 3.0 FMUs in fmus/fmi3/ have one)",
                                  component=comp.name)
            if info.fmi_version not in ("2.0",) and not info.fmi_version.startswith("3."):
                raise MasterError(f"component '{comp.name}': FMI {info.fmi_version} is not "
                                  "supported (FMI 2.0 and 3.0 are)", component=comp.name)
        record = default_record(self.system, self.infos, record_defaults) + list(record)
        self.coupling = check_coupling(self.system, self.infos, params, record, no_feedthrough)
        self.loop_options = (loop_options or LoopOptions()).check()
        self.logger = FmiLogger(echo_log)
        self.load_time = _time.perf_counter() - t0
        self.instances = {}
        self._reset_engine()

    def _load(self, ex):
        cp = self.coupling
        unzipped = unpack(self.system)
        self._unzipped = list(unzipped.values())
        for comp in self.system.components:
            self.instances[comp.name] = MeInstance(comp.name, comp.path, self.infos[comp.name],
                                                   unzipped[comp.path], self.logger)
        order = cp.order
        insts = [self.instances[n] for n in order]
        for inst in insts:
            inst.instantiate()
        for n, inst in zip(order, insts):
            inst.set_values({var: p.value for var, p in cp.parameters.get(n, {}).items()})
        for inst in insts:
            inst.enter_init(ex.start, ex.stop, ex.rtol)
        for n, inst in zip(order, insts):
            inst.configure([l.dst_var for l in cp.links[n]], cp.fetch[n])
        self._plan = ExchangePlan(cp, self.loop_options)
        self._insts = insts
        self._ins = [inst.u for inst in insts]
        self._zinsts = [inst for inst in insts if inst.nz]
        self._dinsts = [inst for inst in insts if inst.discrete]
        self._exchange(ex.start, None)
        for inst in insts:
            inst.exit_init()
        t_event = self._events(ex.start)
        for inst in insts:
            inst.enter_continuous()
        self._slices, n = [], 0
        for inst in insts:
            self._slices.append(slice(n, n + inst.nx))
            n += inst.nx
        x0 = np.concatenate([inst.states() for inst in insts]) if n else np.zeros(0)
        return x0, t_event

    def state_at(self, experiment: MeExperiment, t_at: float, inspect):
        """Integrate from the experiment's start to t_at (start <= t_at <= stop; no CSV, no
        rows) and return inspect(t_at, X) there, the instances still loaded (e.g. for
        :meth:`jacobian`); they are closed after.  An error on the way is raised as it is
        (MasterError naming the component and the time)."""
        ex = experiment
        ex.check()
        if not ex.start <= t_at <= ex.stop:
            raise MasterError(f"t = {t_at!r} s is outside the run {ex.start:g} .. {ex.stop:g} s")
        try:
            x, t_event = self._load(ex)
            t = ex.start
            if t_at > t:
                t, x, _ = self.advance(t, x, t_event, t_at, ex)
            return inspect(t, x)
        finally:
            for inst in self.instances.values():
                inst.close()

    def _row(self, t, X):
        """The recorded values at (t, X); X None: as the FMUs have them (Event Mode: no
        states may be set)."""
        ys = self._exchange(t, X)
        row = [t]
        for i, k, kind in self._rec:
            row.append(ys[i][k] if kind == "y" else self._insts[i].u[k])
        return row

    def run(self, experiment: MeExperiment, csv_path: str | Path, progress=None) -> Result:
        """Integrate and write the CSV (time, then component.variable); returns a Result
        (with .error set, and the rows so far written, if it failed)."""
        ex = experiment
        n_out = ex.check()
        cp = self.coupling
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        columns = ["time"] + [f"{c}.{v}" for c, v in cp.record]
        order = cp.order
        rows, error, terminated, t, k_out, out_times = 0, None, None, ex.start, 1, [ex.start]
        wall0 = _time.perf_counter()
        with deferred(), RowWriter(csv_path, columns) as writer:
            try:
                x, t_event = self._load(ex)
                self._rec = []
                for c, v in cp.record:
                    i = order.index(c)
                    if v in cp.fetch[c]:
                        self._rec.append((i, cp.fetch[c].index(v), "y"))
                    else:
                        dst = [l.dst_var for l in cp.links[c]]
                        if v not in dst:
                            raise MasterError(f"record: '{c}.{v}' is neither an output nor a "
                                              "connected input", component=c, variable=v)
                        self._rec.append((i, dst.index(v), "u"))
                out_times = [ex.start + k * ex.output_interval for k in range(n_out + 1)]
                out_times[-1] = ex.stop   # the stop time always gets its row
                first = self._row(ex.start, x)
                writer.row(first)
                # the recorded signals and the states are checked for divergence at each row
                diverged = Divergence(columns[1:] + [f"state x[{k}]" for k in range(len(x))],
                                      first[1:] + list(x))
                rows, k_out = 1, 1
                wall0 = _time.perf_counter()
                report = Progress(progress, ex.stop)

                def rows_in(t_old, t_new, x_new, dense):
                    """The output rows in (t_old, t_new] (dense() gives the solver's
                    interpolant, made only when a row falls inside the step)."""
                    nonlocal rows, k_out
                    while k_out <= n_out and out_times[k_out] <= t_new + 1e-12 * max(1.0, abs(t_new)):
                        tk = out_times[k_out]
                        xk = x_new if tk >= t_new else dense()(tk)
                        row = self._row(tk, xk)
                        writer.row(row)
                        rows += 1
                        k_out += 1
                        diverged.check(row[1:] + list(xk), tk)
                    report(t_new)
                    check_interrupt(t_new)

                t, x, t_event = self.advance(ex.start, x, t_event, ex.stop, ex, rows_in)
                report.done(t)
            except Terminated as exc:   # an FMU ended the run: not a failure
                terminated, t = exc, exc.time
                if k_out <= n_out and t > out_times[k_out - 1]:   # the row at its time
                    writer.row(self._row(t, None))
                    rows += 1
            except MasterError as exc:
                error = exc
                t = self.t_reached if self.t_reached is not None else t
            finally:
                for inst in self.instances.values():
                    inst.close()
                remove_unpacked(getattr(self, "_unzipped", ()))
        wall = _time.perf_counter() - wall0
        completed = error is None and terminated is None
        if error is not None:
            try:
                (csv_path.parent / "error.txt").write_text(str(error) + "\n")
            except OSError:  # the error itself may be the full disk: the Result still has it
                pass
        return Result(csv_path, columns, rows, t, completed, wall, self.load_time, self.steps,
                      error, {"nfev": self.nfev, "method": ex.method, "rtol": ex.rtol,
                              "atol": ex.atol, "events": {k: int(v) for k, v in self.events.items()},
                              "jacobian": check_jacobian(ex.jacobian, ex.method),
                              **self.solver_stats()}, terminated)

@dataclass
class SolverOptions:
    """The integrator of an ME FMU wrapped for co-simulation: a scipy solver (METHODS), its
    tolerances and largest step."""
    method: str = "DOP853"
    rtol: float = 1e-8
    atol: float = 1e-8
    max_step: float = math.inf
    #: the Jacobian of an implicit method (jacobian.JACOBIANS): "auto" is the FMU's
    #: directional derivatives where it provides them
    jacobian: str = "auto"

    def check(self, name):
        try:
            MeExperiment(0.0, 1.0, 1.0, self.method, self.rtol, self.atol, self.max_step,
                         self.jacobian).check()
        except MasterError as exc:
            raise MasterError(f"component '{name}': {str(exc).replace('experiment: ', '')}",
                              component=name) from None
        return self


class MeCsInstance(MeEngine):
    """A Model Exchange FMU (FMI 2.0 or 3.0) stepped by the co-simulation master: the
    inputs set at a communication point are held over the step, and the FMU is integrated
    from t to t + h by a scipy solver of its own (:class:`SolverOptions`) with time, step and
    state events handled as the coupled ME master handles them (MeEngine.advance).  When
    its inputs change at a communication point and the FMU has event indicators or has
    announced a time event, the event iteration runs there first (a change of a held input
    is a discontinuity).  The CS instance protocol of fltrack.master.instances."""

    def __init__(self, name, path, info, unzipdir, logger, options: SolverOptions | None = None):
        from .wiring import Coupling
        self.name, self.path, self.info, self.logger = name, path, info, logger
        self.options = (options or SolverOptions()).check(name)
        self.inst = MeInstance(name, path, info, unzipdir, logger)
        self._insts = [self.inst]
        self.instances = {name: self.inst}
        # the engine's own (empty) wiring: the co-simulation master sets the inputs
        self._plan = ExchangePlan(Coupling([name], {name: []}, {name: []}, [], {}))
        self._reset_engine()
        self._dinsts = []           # the inputs are held over a step: none changes inside
        self._x = None
        self._t_event = None
        self._dirty = False

    # the engine's exchange: time and states only (no connections inside)
    def _exchange(self, t, X, update=None):
        if X is not None:
            self.inst.set_time_states(t, X)
        if update is not None:
            update(self.inst)

    def instantiate(self):
        self.inst.instantiate()

    def setup(self, start, stop):
        self._start, self._stop, self.t = start, stop, start

    def set_parameters(self, params):
        self.inst.set_values({var: p.value for var, p in params.items()})

    def configure(self, inputs, outputs):
        self._io = (list(inputs), list(outputs))

    def enter_init(self):
        self.inst.enter_init(self._start, self._stop, self.options.rtol)
        self.inst.configure(*self._io)
        self._ins = [self.inst.u]
        self._zinsts = [self.inst] if self.inst.nz else []
        self._slices = [slice(0, self.inst.nx)]

    def exit_init(self):
        self.inst.exit_init()
        self._t_event = self._events(self._start)
        self.inst.enter_continuous()
        self._x = self.inst.states()
        self._dirty = False

    def set_inputs(self, values, t):
        u = self.inst.u
        if list(u[:self.inst.n_in]) != list(values):
            u[:self.inst.n_in] = values
            self._dirty = True
            self.inst.set_inputs(t)

    def get_outputs(self, t):
        return self.inst.get_outputs(t)

    def do_step(self, t, h):
        inst = self.inst
        if (self._dirty and (inst.nz or self._t_event is not None)) or inst.discrete_pending():
            # a held input changed: an event at t (a discrete input is set in Event Mode only)
            inst.enter_event()
            inst.set_inputs(t)
            self._t_event = self._events(t)
            inst.enter_continuous()
            self._x = inst.states()
        self._dirty = False
        try:
            t_end, self._x, self._t_event = self.advance(t, self._x, self._t_event, t + h,
                                                         self.options)
        except Terminated:
            raise
        except MasterError as exc:
            if exc.component is None:   # the solver's own failure: say whose
                raise MasterError(f"component '{self.name}' (Model Exchange, integrated by the "
                                  f"master): {exc}", component=self.name, time=exc.time) from None
            raise
        self.inst.set_time_states(t + h, self._x)
        self.t = t + h

    def save_state(self):
        if self.inst.nz or self._t_event is not None:
            raise MasterError(f"component '{self.name}': the adaptive step cannot save the state "
                              "of a Model Exchange FMU with events (discrete states)",
                              component=self.name)
        return (np.array(self._x), self.t, list(self.inst.u[:self.inst.n_in]))

    def restore_state(self, state):
        x, t, u = state
        self._x, self.t = np.array(x), t
        self.inst.u[:self.inst.n_in] = u
        self.inst.set_inputs(t)
        self.inst.set_time_states(t, self._x)

    def free_state(self, state):
        pass

    def close(self):
        self.inst.close()


def _terminated(inst, t, how):
    """The Terminated of an ME instance that asked to end the simulation at t."""
    return Terminated(inst.name, Path(inst.path).name, t, how,
                      inst.logger.messages(inst.name, "ok")[-5:])   # its last words, info too


def run_model_exchange(system, experiment: MeExperiment, csv_path: str | Path,
                       parameter_sets: Iterable[dict] = (), record: Iterable[str] = (),
                       raise_on_error: bool = True) -> Result:
    me = ModelExchange(system, parameter_sets, record)
    result = me.run(experiment, csv_path)
    if result.error is not None and raise_on_error:
        raise result.error
    return result
