"""The coupled Model Exchange master: the ME FMUs of an SSP system integrated together by
one scipy solver.  fmpy simulates one ME FMU at a time; this integrates several, connected.

Each component's continuous states are stacked into one vector X.  At every right-hand-side
evaluation f(t, X) the master sets the time and each component's states, then resolves the
connections in feedthrough order -- a component's inputs are set from outputs already read
at (t, X) before its own outputs are read -- and finally collects the state derivatives.
So the coupling is exact at every evaluation and the only error is the solver's: this is
the model-exchange reference a co-simulation is verified against (``fltrack verify``).

Calling sequence per instance (FMI 2.0 and FMI 3.0 ME; mixed systems are fine; what each
state allows: :mod:`fltrack.master.me_instance`, docs/toolchains.md section 9):
instantiate -> parameters and unconnected inputs -> enter initialization mode (start,
stop, tolerance) -> connected inputs in feedthrough order -> exit initialization mode ->
event iteration -> continuous-time mode -> states.  Discrete inputs are set in
initialization and event mode only: when one's source changed, the accepted step's end is
an event (an input event) whose iteration sets it.  An FMU's request to end the simulation
(terminateSimulation) ends the run normally (errors.Terminated, Result.terminated).  While integrating, after every accepted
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
import time as _time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .errors import MasterError, Terminated
from .exchange import ExchangePlan, LoopOptions
from .experiment import MeExperiment, Progress, Result
from .fmi_log import FmiLogger
from .interrupts import check as check_interrupt
from .interrupts import deferred
from .output_size import check_output_size
from .jacobian import check_jacobian
from .me_instance import MeInstance
from .rows import Divergence, RowWriter
from .system import model_infos, read_with_parameters, remove_unpacked, unpack
from .wiring import check_coupling, default_record

# the engine and the ME FMU in co-simulation, re-exported (the names users and tests import here)
from .me_cs import MeCsInstance, SolverOptions  # noqa: F401
from .me_engine import MeEngine, terminated_error  # noqa: F401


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
        """The recorded values at (t, X); X None: the outputs as the FMUs have them, nothing
        set (after a request to end the simulation)."""
        ys = self._exchange(t, X) if X is not None else [inst.get_outputs(t) for inst in self._insts]
        row = [t]
        for i, k, kind in self._rec:
            row.append(ys[i][k] if kind == "y" else self._insts[i].u[k])
        return row

    def run(self, experiment: MeExperiment, csv_path: str | Path, progress=None,
            tap=None) -> Result:
        """Integrate and write the CSV (time, then component.variable); returns a Result
        (with .error set, and the rows so far written, if it failed); tap(row): each row once
        written (the streaming figures: fltrack.studies.metrics)."""
        ex = experiment
        n_out = ex.check()
        cp = self.coupling
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        columns = ["time"] + [f"{c}.{v}" for c, v in cp.record]
        check_output_size(csv_path, n_out + 1, len(columns), ex.max_values)
        order = cp.order
        rows, error, terminated, t, k_out, out_times = 0, None, None, ex.start, 1, [ex.start]
        wall0 = _time.perf_counter()
        with deferred(), RowWriter(csv_path, columns, tap=tap) as writer:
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
                    try:
                        writer.row(self._row(t, None))
                        rows += 1
                    except MasterError as exc2:   # the FMU refused even that: say so
                        error, terminated = exc2, None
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


def run_model_exchange(system, experiment: MeExperiment, csv_path: str | Path,
                       parameter_sets: Iterable[dict] = (), record: Iterable[str] = (),
                       raise_on_error: bool = True) -> Result:
    me = ModelExchange(system, parameter_sets, record)
    result = me.run(experiment, csv_path)
    if result.error is not None and raise_on_error:
        raise result.error
    return result
