"""The integration engine of the Model Exchange masters (model_exchange.py, me_cs.py): the
stacked right-hand side and its Jacobian, the event iteration, state-event location and
the solver loop between events (:meth:`MeEngine.advance`).  The calling sequence and the
event rules are in model_exchange.py's docstring."""
from pathlib import Path

import numpy as np

from .errors import MasterError, Terminated
from .jacobian import JacobianStats, assemble, check_jacobian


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
                raise terminated_error(state["term"], t, "terminateSimulation from "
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
                        raise terminated_error(inst, t, "terminateSimulation from "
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


def terminated_error(inst, t, how):
    """The Terminated of an ME instance that asked to end the simulation at t."""
    return Terminated(inst.name, Path(inst.path).name, t, how,
                      inst.logger.messages(inst.name, "ok")[-5:])   # its last words, info too
