"""The co-simulation master: loads the FMUs named in an SSP system, checks the wiring, steps
them with a fixed (or adaptive) communication step and records results to CSV.

Every FMU kind takes part (``fltrack.master.instances``): FMI 2.0 and FMI 3.0 Co-Simulation
FMUs step themselves; Model-Exchange-only FMUs (FMI 2.0 or 3.0) are integrated over each
step by the master with their inputs held (``model_exchange.MeCsInstance``); mixed in one
system.

Algorithms (``algorithm=``):

* ``gauss-seidel`` (default): the components step one after the other in the order of the
  feedthrough graph (a component whose outputs depend algebraically on an input comes after
  the source of that input).  Each component's inputs are set just before it steps, from the
  latest outputs: components earlier in the order have already reached t + h.  The members
  of an algebraic loop step one after the other too, then the loop is solved at t + h.
* ``jacobi``: all components step from t to t + h with inputs from time t; then the
  outputs at t + h are exchanged in feedthrough order.

Either way the exchange at a communication point (:mod:`fltrack.master.exchange`) resolves
direct feedthrough in that order, algebraic loops by iteration, so every input seen at t is
consistent with the outputs at t.  Per step each FMI 2 component gets exactly one batched
fmi2SetReal, one fmi2DoStep and one fmi2GetReal, with value references resolved once into
preallocated ctypes arrays and every call's arguments prebuilt (units of another factor
converted on the way); an FMU fed only by FMUs gets its inputs copied buffer to buffer
(:func:`fltrack.master.instances.direct_inputs`).

Errors: every problem found before stepping (unknown component or variable, wrong causality
or type, incompatible units, input driven twice, bad parameter name or type, bad component
options, bad experiment) raises :class:`MasterError` naming the file, line, component and
variable.  An FMU error while running, or an algebraic loop that does not converge, stops
the run: the error names the component, the FMI function or the variable, the time and the
FMU's own log messages, and the results recorded so far are written.

An FMU that asks to end the simulation (:class:`fltrack.master.errors.Terminated`: FMI 2
fmi2DoStep returns fmi2Discard with fmi2GetBooleanStatus(fmi2Terminated) true, FMI 3
fmi3DoStep's terminateSimulation, a Model Exchange FMU's event update) ends the run
normally: if it completed the step, the other components finish it, the row at its end is
written (an output time or not) and the run ends there; a request before the step's end (or
with the adaptive step) ends it at the last row written.  Result.terminated says so; the
Result has no error.
"""
import ctypes
import dataclasses
import math
import time as _time
from collections.abc import Callable, Iterable
from pathlib import Path

from .errors import MasterError, Terminated, suggest
from .exchange import ExchangePlan, LoopOptions, convert, gather, runs
from .experiment import ALGORITHMS, Experiment, Progress, Result
from .fmi_log import FmiLogger
from .interrupts import check as check_interrupt
from .interrupts import deferred
from .output_size import check_output_size, check_time_resolution
from .instances import CoreInstance, Fmu3Instance, FmuInstance, core_for
from .model_info import model_info_from_interface
from .rows import Divergence, RowWriter
from .stepping import Ended, direct_inputs, fused_advance, fused_calls
from .system import model_infos, read_with_parameters, remove_unpacked, unpack
from .wiring import check_coupling, default_record, feedthrough_order


FEEDTHROUGH = ("declared", "measured")


class CoSimulation:
    """A checked, loaded system ready to run.

    system: path of an .ssd/.ssp/folder, or a SystemDef.
    parameter_sets: extra {"component.variable": Parameter} dicts applied after the SSD's own
    bindings (e.g. the scenario's .ssv files and command-line overrides).
    instances: "fmu" (default) or "core" to loop the model cores in this process instead.
    no_feedthrough: "component.output" patterns (fnmatch) of outputs declared to depend on
    no input directly (for FMUs whose model description cannot say so).
    feedthrough: "declared" (the model descriptions, FMI rule for outputs without
    dependencies, and no_feedthrough) or "measured" (perturb each connected input at
    initialization and watch the outputs: the order and the algebraic loops follow what was
    found); measure_feedthrough: measure and report without using it.
    loop_options: how algebraic loops are solved (:class:`fltrack.master.exchange.LoopOptions`).
    isolate: run every FMU (True) or the named ones in a worker process of its own
    (:mod:`fltrack.master.isolation`; also ``isolate = true`` in a component's options);
    call_timeout: seconds an isolated FMU may take to answer (default
    ``isolation.DEFAULT_CALL_TIMEOUT``; also per component).
    allow_external: component sources outside the system file's folder (True: anywhere, or
    a list of further folders; :func:`fltrack.ssp.read_system`).
    keep_loaded: after a run, reset the FMUs (fmi2Reset / fmi3Reset) instead of freeing
    them, so that the next run (after :meth:`set_parameters`) reuses the loaded libraries
    and instances (a sweep's worker); a reset that fails, an interrupted run or an
    instance kind without reset (isolated, model exchange) frees them as usual, and the
    next run loads them again.  :meth:`close` frees them.
    """

    def __init__(self, system, parameter_sets: Iterable[dict] = (), record: Iterable[str] = (),
                 instances: str = "fmu", echo_log: bool = False, record_defaults: bool = True,
                 no_feedthrough: Iterable[str] = (), feedthrough: str = "declared",
                 measure_feedthrough: bool = False, loop_options: LoopOptions | None = None,
                 component_options: dict | None = None, isolate: bool | Iterable[str] = False,
                 call_timeout: float | None = None, allow_external=False,
                 keep_loaded: bool = False):
        t0 = _time.perf_counter()
        if feedthrough not in FEEDTHROUGH:
            raise MasterError(f"feedthrough must be one of {', '.join(FEEDTHROUGH)}, not "
                              f"{feedthrough!r}")
        self.feedthrough = feedthrough
        self.measure_feedthrough = measure_feedthrough
        self.feedthrough_report = []
        self.loop_options = (loop_options or LoopOptions()).check()
        self.system, params = read_with_parameters(system, parameter_sets, allow_external)
        self.logger = FmiLogger(echo_log)
        self.instances = {}
        self.infos = {}
        self.kind = instances
        if instances not in ("fmu", "core"):
            raise MasterError(f"instances must be 'fmu' or 'core', not {instances!r}")
        if instances == "fmu":
            self.infos = model_infos(self.system)
        if instances == "core":
            for comp in self.system.components:
                self.infos[comp.name] = model_info_from_interface(core_for(comp.path).interface)
        self.kinds = {}
        self.solver_options = {}
        self._paths = {c.name: c.path for c in self.system.components}
        options = dict(component_options or {})
        for name in options:
            if name not in self.infos:
                raise MasterError(f"component options: no component named '{name}'"
                                  f"{suggest(name, self.infos)}", component=name)
        self.isolated = {}   # component -> call timeout [s] (None: the default)
        if not isinstance(isolate, bool):
            isolate = list(isolate)
            for name in isolate:
                if name not in self.infos:
                    raise MasterError(f"isolate: no component named '{name}'"
                                      f"{suggest(name, self.infos)}", component=name)
        for name, info in self.infos.items():
            opts = dict(options.get(name, {}))
            if opts:   # (me_cs: the ME instances' module, loaded only to check options)
                from .me_cs import check_component_options
                check_component_options(name, opts)
            iso = _isolation(name, opts, isolate, call_timeout)
            self.kinds[name], self.solver_options[name] = self._kind(name, info, opts)
            if iso is not False:
                if self.kinds[name] == "core":
                    raise MasterError(f"component '{name}': isolation runs an FMU in a worker "
                                      "process; the in-process cores (instances='core') have "
                                      "no FMU to isolate", component=name)
                self.isolated[name] = iso
        record = default_record(self.system, self.infos, record_defaults) + list(record)
        self._checks = (record, list(no_feedthrough))
        self.coupling = check_coupling(self.system, self.infos, params, record, no_feedthrough)
        self.load_time = _time.perf_counter() - t0
        self.keep_loaded = keep_loaded
        self._loaded = False
        self._instantiated = False
        self._plan = None

    def set_parameters(self, parameter_sets: Iterable[dict] = ()):
        """New parameter sets for the next run (applied after the SSD's bindings, as in the
        constructor), checked the same way; the loaded FMUs stay (see keep_loaded)."""
        _, params = read_with_parameters(self.system, parameter_sets)
        self.coupling = check_coupling(self.system, self.infos, params, *self._checks)

    def close(self):
        """Free the FMUs (a keep_loaded master keeps them between runs)."""
        self._close()

    def _kind(self, name, info, opts):
        """How a component is stepped: ("cs2" | "cs3" | "me" | "core", SolverOptions or None).
        An FMU with Co-Simulation steps itself; one with Model Exchange only (or with
        interface = "me" in its component options) is integrated by the master."""
        if self.kind == "core":
            return "core", None
        path = self._paths[name]
        version = info.fmi_version
        if version != "2.0" and not version.startswith("3."):
            raise MasterError(f"component '{name}': {path} is an FMI {version} FMU; the masters "
                              "run FMI 2.0 and 3.0", component=name)
        interface = opts.pop("interface", None)
        if interface not in (None, "cs", "me"):
            raise MasterError(f"component '{name}': interface must be 'cs' or 'me', not "
                              f"{interface!r}", component=name)
        if interface == "cs" and not info.can_cs:
            raise MasterError(f"component '{name}': {path} has no Co-Simulation interface",
                              component=name)
        if interface == "me" and not info.can_me:
            raise MasterError(f"component '{name}': {path} has no Model Exchange interface",
                              component=name)
        if not (info.can_cs or info.can_me):
            raise MasterError(f"component '{name}': {path} declares neither Co-Simulation nor "
                              "Model Exchange", component=name)
        if interface == "me" or not info.can_cs:
            unknown = set(opts) - {"method", "rtol", "atol", "max_step", "jacobian"}
            if unknown:
                raise MasterError(f"component '{name}': unknown option(s) {sorted(unknown)}; a "
                                  "Model Exchange component takes method, rtol, atol, max_step, "
                                  "jacobian",
                                  component=name)
            from .model_exchange import SolverOptions   # loaded for ME components only
            return "me", SolverOptions(**opts).check(name)
        if opts:
            raise MasterError(f"component '{name}': option(s) {sorted(opts)} apply to Model "
                              "Exchange components only (this one steps itself: Co-Simulation)",
                              component=name)
        return ("cs2" if version == "2.0" else "cs3"), None

    def _load(self):
        t0 = _time.perf_counter()
        unzipped = unpack(self.system) if self.kind == "fmu" else {}
        self._unzipped = list(unzipped.values())
        for comp in self.system.components:
            info = self.infos[comp.name]
            kind = self.kinds[comp.name]
            if comp.name in self.isolated:
                from .isolation import WorkerInstance   # (multiprocessing: when isolating)
                inst = WorkerInstance(comp.name, comp.path, kind, info, unzipped[comp.path],
                                      self.logger, self.solver_options[comp.name],
                                      self.isolated[comp.name])
            elif kind == "cs2":
                inst = FmuInstance(comp.name, comp.path, info, unzipped[comp.path], self.logger)
            elif kind == "cs3":
                inst = Fmu3Instance(comp.name, comp.path, info, unzipped[comp.path], self.logger)
            elif kind == "me":
                from .model_exchange import MeCsInstance
                inst = MeCsInstance(comp.name, comp.path, info, unzipped[comp.path], self.logger,
                                    self.solver_options[comp.name])
            else:
                inst = CoreInstance(comp.name, core_for(comp.path), info)
            self.instances[comp.name] = inst
        self.load_time += _time.perf_counter() - t0
        self._loaded = True

    def run(self, experiment: Experiment, csv_path: str | Path,
            progress: Callable[[float, float, float], None] | None = None,
            tap=None) -> Result:
        """Run the experiment and write the CSV; returns a Result.  On an FMU error the
        partial results are written and the Result carries the MasterError (re-raised by the
        caller if wanted: see :func:`run_system`).  tap: told the columns and each row once written (the
        streaming figures: fltrack.studies.metrics)."""
        n_steps, every = experiment.check()
        algorithm = ALGORITHMS[experiment.algorithm]
        cp = self.coupling
        csv_path = Path(csv_path)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        columns = ["time"] + [f"{c}.{v}" for c, v in cp.record]
        rec_pos = [(c, cp.fetch[c].index(v)) for c, v in cp.record]
        check_output_size(csv_path, experiment.rows(), len(columns), experiment.max_values)
        if not experiment.adaptive:
            check_time_resolution(experiment.start, experiment.stop, experiment.step)
        rows = 0
        t = experiment.start
        last_written = None
        error = terminated = None
        self._rows, self._last_written, self._steps_done = 0, None, 0
        self._stats = None
        wall0 = _time.perf_counter()
        with deferred(), RowWriter(csv_path, columns, tap=tap) as writer:
            try:
                if not self._loaded:
                    self._load()
                self.logger.ensure()
                wall0 = _time.perf_counter()
                t, rows, last_written = self._simulate(experiment, algorithm, n_steps, every,
                                                       writer, rec_pos, progress)
            except Terminated as exc:   # an FMU ended the run: not a failure
                terminated = exc
                rows = self._rows
                last_written = self._last_written
            except MasterError as exc:
                error = exc
                rows = self._rows
                last_written = self._last_written
            finally:
                if not (self.keep_loaded and self._reset(error)):
                    self._close()
        wall = _time.perf_counter() - wall0
        stats = dict(self._stats or {})
        if self._plan is not None and self._plan.loops:
            stats["algebraic_loops"] = {"loops": self._plan.loop_names,
                                        "method": self.loop_options.method,
                                        "tolerance": self.loop_options.tolerance,
                                        **self._plan.stats.as_dict()}
        if self.feedthrough_report:
            stats["feedthrough"] = {"used": self.feedthrough, "measured": self.feedthrough_report}
        return Result(csv_path, columns, rows, last_written, error is None and terminated is None,
                      wall, self.load_time, self._steps_done, error, stats or None, terminated)

    def _simulate(self, ex, algorithm, n_steps, every, writer, rec_pos, progress):
        cp = self.coupling
        self._rows, self._last_written, self._steps_done = 0, None, 0
        t0, h = ex.start, ex.step
        by_name = self.instances
        if not self._instantiated:
            for n in cp.order:
                by_name[n].instantiate()
            self._instantiated = True
        for n in cp.order:
            c = by_name[n]
            c.setup(t0, ex.stop)
            c.set_parameters(cp.parameters.get(n, {}))
            c.configure([l.dst_var for l in cp.links[n]], cp.fetch[n])
        self._check_log("setting parameters", t0)
        for n in cp.order:
            by_name[n].enter_init()
        # the structures below follow the order; arrange() builds them (again, if the
        # feedthrough measured at initialization changes the order)
        st = {}
        values = {n: [_start(self.infos[n], l.dst_var) for l in cp.links[n]] for n in cp.order}

        def arrange(cp):
            plan = ExchangePlan(cp, self.loop_options)
            order = cp.order
            position = {n: i for i, n in enumerate(order)}
            st.update(plan=plan, inst=[by_name[n] for n in order],
                      ins=[values[n] for n in order],
                      outs=[st.get("outs_by", {}).get(n) for n in order],
                      sources=[runs(links) or None for links in plan.links],
                      rec=[(position[c], p) for c, p in rec_pos])
            self._plan = plan

        arrange(cp)
        clock = [t0]

        def read(i):
            try:
                st["outs"][i] = st["inst"][i].get_outputs(clock[0])
            except Terminated as exc:   # the answer of a posted do_step (isolation)
                end_at(i, exc, clock[0])
                st["outs"][i] = st["inst"][i].get_outputs(clock[0])
            return st["outs"][i]

        def exchange(t):
            """Make all outputs consistent at t (the exchange step)."""
            clock[0] = t
            inst, ins = st["inst"], st["ins"]
            st["plan"].resolve(ins, read, lambda i: inst[i].set_inputs(ins[i], t), t=t)

        exchange(t0)
        for n in cp.order:
            by_name[n].exit_init()
        self._check_log("initialization", t0)
        exchange(t0)
        self._check_log("initialization", t0)
        if self.feedthrough == "measured" or self.measure_feedthrough:
            measured = self._measure_feedthrough(t0, st, read, exchange)
            if self.feedthrough == "measured":
                infos = {n: dataclasses.replace(
                    info, feedthrough={o: measured.get(n, {}).get(o, set())
                                       for o, v in info.variables.items() if v.causality == "output"})
                    for n, info in self.infos.items()}
                order, loops = feedthrough_order([c.name for c in self.system.components],
                                                 cp.links, infos, cp.fetch)
                st["outs_by"] = dict(zip(cp.order, st["outs"]))
                cp = dataclasses.replace(cp, order=order, loops=loops)
                self.coupling = cp
                arrange(cp)
                exchange(t0)
                self._check_log("initialization", t0)
        plan, inst, outs, ins, sources = (st[k] for k in ("plan", "inst", "outs", "ins", "sources"))
        rec = st["rec"]
        ncomp = len(inst)
        # every exchanged (fetched) output is checked for divergence at each row
        diverged = Divergence([f"{n}.{v}" for n in cp.order for v in cp.fetch[n]],
                              [y for o in outs for y in o])

        # the recorded columns as contiguous slices of the output buffers (a row is a few
        # slices, not one indexing per column)
        rec_runs = runs([(None, a, b) for a, b in rec])
        # an FMU's output buffer (a ctypes array, the same object at every step) read through
        # a memoryview of its doubles: iterating that is several times quicker
        bufs = list(outs)
        views = [memoryview(o).cast("B").cast("d") if isinstance(o, ctypes.Array) else None
                 for o in bufs]

        def write(t):
            now = [v if o is b and v is not None else o for o, b, v in zip(outs, bufs, views)]
            row = [t]
            for a, b, e in rec_runs:
                row += now[a][b:e]
            writer.row(row)  # csv writes repr(float)
            self._rows += 1
            self._last_written = t
            diverged.check_buffers(now, t)

        write(t0)
        conversions = plan.conversions
        blocks = plan.blocks

        # inputs copied buffer to buffer where every source is an FMU (instances.direct_inputs)
        direct = [None if plan.loops or conversions[i] or src is None
                  else direct_inputs(inst[i], src, inst) for i, src in enumerate(sources)]

        def step_one(i, t, h):
            c = inst[i]
            src = sources[i]
            if direct[i] is not None:
                direct[i](t)
            elif src is not None:
                if len(src) == 1:
                    a, b, e = src[0]
                    values = outs[a][b:e]
                else:
                    values = gather(outs, src)
                if conversions[i]:
                    values = convert(list(values), conversions[i])
                if plan.loops:
                    ins[i][:] = values
                c.set_inputs(values, t)
            stepped(i, t, h)
            try:
                outs[i] = inst[i].get_outputs(t + h)
            except Terminated as exc:   # the answer of a posted do_step (isolation)
                end_at(i, exc, t + h)
                outs[i] = inst[i].get_outputs(t + h)

        ended = []   # the Terminated of an FMU that completed the step and asked to end

        def stepped(i, t, h):
            """do_step of component i; a request to end the simulation at the step's end is
            kept (the others finish the step, the row at t + h is written, then the run ends:
            see the loop below); one before the step's end ends the run now."""
            try:
                inst[i].do_step(t, h)
            except Terminated as exc:
                end_at(i, exc, t + h)

        def end_at(i, exc, t_end):
            """Component i asked to end the simulation (exc) in the step to t_end."""
            if ex.adaptive or (exc.time is not None
                               and exc.time < t_end - 1e-9 * max(1.0, abs(t_end))):
                raise exc
            exc.time = t_end
            ended.append(exc)
            inst[i] = Ended(inst[i])   # its inputs are not set again

        fused = fused_calls(inst, direct, sources) if (
            algorithm == "gauss-seidel" and not plan.loops and not ex.adaptive) else None
        advance_fused = fused_advance(fused, end_at) if fused is not None else None

        def advance(t, h):
            """One communication step of every component, from t to t + h."""
            if fused is not None:
                advance_fused(t, h)
            elif algorithm == "gauss-seidel" and not plan.loops:
                for i in range(ncomp):
                    step_one(i, t, h)
            elif algorithm == "gauss-seidel":
                # a loop's members step one after the other, then the loop is solved at t + h
                clock[0] = t + h
                for a, b, loop in blocks:
                    for i in range(a, b):
                        step_one(i, t, h)
                    if loop is not None:
                        plan.solve_loop(loop, ins, read,
                                        lambda i: inst[i].set_inputs(ins[i], t + h), outs, t + h)
            else:
                for i in range(ncomp):
                    stepped(i, t, h)
                exchange(t + h)

        if ex.adaptive:
            from .adaptive import adaptive_loop
            return adaptive_loop(self, ex, inst, outs, advance, exchange, write, progress)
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
            if k % every == 0 or k == n_steps or ended:  # the stop time always gets its row
                write(t)
                report(t)
            if ended:
                raise ended[0]
            check_interrupt(t)
        report.done(t)
        return t, self._rows, self._last_written

    def _measure_feedthrough(self, t0, st, read, exchange):
        """{component: {output: inputs it was found to depend on}} at initialization: each
        connected input in turn is perturbed by 1e-6 (1 + |u|) and restored, and a fetched
        output that changes depends on it.  (A dependency whose gain vanishes at this
        operating point is not seen.)  Fills feedthrough_report, declared against found."""
        plan, inst, ins = st["plan"], st["inst"], st["ins"]
        found = {}
        self.feedthrough_report = []
        for i, name in enumerate(plan.order):
            deps = {o: set() for o in plan.outputs[i]}
            if plan.inputs[i]:
                base = list(read(i))
                for k, var in enumerate(plan.inputs[i]):
                    u = ins[i][k]
                    ins[i][k] = u + 1e-6 * (1.0 + abs(u))
                    inst[i].set_inputs(ins[i], t0)
                    y = list(read(i))
                    ins[i][k] = u
                    for j, o in enumerate(plan.outputs[i]):
                        if y[j] != base[j]:
                            deps[o].add(var)
                inst[i].set_inputs(ins[i], t0)
                read(i)
            found[name] = deps
            info = self.infos[name]
            connected = set(plan.inputs[i])
            outs = [o for o in plan.outputs[i] if info.variables[o].causality == "output"]
            declared = {(o, u) for o in outs for u in info.depends(o) & connected}
            measured = {(o, u) for o in outs for u in deps[o]}
            how = ("undeclared: every input, by the FMI rule" if info.undeclared & set(outs)
                   else "from the model description")
            line = (f"{name}: declared {len(declared)} dependencies of connected outputs on "
                    f"connected inputs ({how}), measured {len(measured)}")
            extra = sorted(measured - declared)
            if extra:
                line += ("; NOT DECLARED but measured: "
                         + ", ".join(f"{o} <- {u}" for o, u in extra[:5])
                         + (f" and {len(extra) - 5} more" if len(extra) > 5 else ""))
            self.feedthrough_report.append(line)
        exchange(t0)
        return found

    def _check_log(self, phase, t):
        for name, inst in self.instances.items():
            errs = self.logger.messages(name, "error")
            if errs:
                raise MasterError(f"component '{name}' reported an error during {phase} "
                                  f"(t = {t:.6g} s)", component=name, time=t,
                                  log=self.logger.messages(name))

    def _reset(self, error) -> bool:
        """Reset every instance for the next run (keep_loaded); False if that is not possible
        (then the caller frees them)."""
        from .interrupts import Interrupted
        if (not self._instantiated or isinstance(error, Interrupted)
                or not all(hasattr(i, "reset") for i in self.instances.values())):
            return False
        try:
            for inst in self.instances.values():
                inst.reset()
        except Exception:
            return False
        self.logger.clear()
        return True

    def _close(self):
        self._instantiated = False
        for inst in self.instances.values():
            try:
                inst.close()
            except Exception:
                pass
        self.instances = {}
        remove_unpacked(getattr(self, "_unzipped", ()))
        self._unzipped = []
        self._loaded = False


def run_system(system, experiment: Experiment, csv_path: str | Path,
               parameter_sets: Iterable[dict] = (), record: Iterable[str] = (),
               instances: str = "fmu", progress=None, raise_on_error: bool = True) -> Result:
    """Load, check and run a system; returns the Result (raises MasterError on failure
    after writing the partial results, unless raise_on_error is False)."""
    sim = CoSimulation(system, parameter_sets, record, instances)
    result = sim.run(experiment, csv_path, progress)
    if result.error is not None and raise_on_error:
        raise result.error
    return result


def _isolation(name, opts, isolate, call_timeout):
    """The call timeout of an isolated component (None: the default), or False if it runs in
    this process: its options' isolate / call_timeout (popped from opts) over the master's."""
    iso = opts.pop("isolate", None)
    timeout = opts.pop("call_timeout", None)
    if iso is not None and not isinstance(iso, bool):
        raise MasterError(f"component '{name}': isolate must be true or false, not {iso!r}",
                          component=name)
    if iso is None:
        iso = isolate if isinstance(isolate, bool) else name in set(isolate)
    timeout = call_timeout if timeout is None else timeout
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not timeout > 0 or not math.isfinite(timeout)):
        raise MasterError(f"component '{name}': call_timeout must be a number of seconds > 0, "
                          f"not {timeout!r}", component=name)
    return (None if timeout is None else float(timeout)) if iso else False


def _start(info, name):
    """An input's start value as a float (0.0 if it declares none): what an input buffer
    holds before its first exchange."""
    try:
        return float(info.variables[name].start)
    except (TypeError, ValueError):
        return 0.0
