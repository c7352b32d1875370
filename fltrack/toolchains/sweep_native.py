"""A sweep's runs in a native loop, when every component of its system is a C FMU.

A sweep's worker (:func:`fltrack.studies.sweep.engine.run_one`) asks :func:`native_row` first
when the sweep was given it (``fltrack sweep`` does: ``run_sweep(native=native_row)``): for a
system whose components are all FMI 2.0 / 3.0 Co-Simulation FMUs with C binaries (the
compiled set, fmus/compiled/, or any FMU whose binary needs no libpython:
fltrack.toolchains.c_host.needs_libpython), Gauss-Seidel with a fixed step, no algebraic
loop, no unit conversion, no isolation and no feedthrough measuring, the run goes through the
plain C host used as a library (fltrack.toolchains.native: fmi2_host.c's own loop) and its
figures (max ||y|| and max ||o_A - o_r|| over the last window, the peak thrust and torque,
t_end) are computed in C while it steps: no row is written and none is read back.  Anything
else -- a Python FMU, another algorithm, FLTRACK_SWEEP_NATIVE=0 in the workers'
environment -- returns None and the run goes through the master as before.

Same numbers as the master's run of the same sample: the C host makes the master's FMI calls
in the master's order (its CSV equals the master's byte for byte: system_tests/test_c_host.py),
except that each run instantiates and frees its instances where the master resets them
(fmi2Reset): a compiled FMU's state after either is its start state.  The figures follow
fltrack.studies.results.vehicle_series with numpy's rounding (fmi2_batch.c), and go through
the same :func:`fltrack.studies.metrics.rounded` and :func:`fltrack.studies.sweep.engine.classify`; the divergence
check is fltrack.master.rows.Divergence on the same values (its Diverged, same message).  A
run that fails in an FMU (an FMI error, an error it logged, a request to end the run) is run
again through the master, so its row is the master's own, message included: only failing
runs pay for it.  The equality is tested on a 50-run Monte Carlo sample
(system_tests/test_sweep_native.py).
"""
import os
from pathlib import Path

from ..master import MasterError
from ..master.rows import Divergence, Diverged
from ..studies.sweep import engine

#: set to "0" in a sweep's environment to run every run through the master
ENV = "FLTRACK_SWEEP_NATIVE"

_SYSTEMS = {}     # this process's native systems by engine._cache_key (None: not native)


class NotNative(Exception):
    """Why a system does not run natively (it goes through the master)."""


def enabled() -> bool:
    return os.environ.get(ENV, "1") != "0"


def native_row(ctx, run, t0):
    """The row of run through the native loop, or None (the master runs it)."""
    if not enabled():
        return None
    from ..studies.sweep.spec import run_scenario_of
    try:
        scenario = run_scenario_of(ctx["scenario"], run)
        key = _key(scenario, ctx["fmu_set"])
    except MasterError:
        return None
    if key not in _SYSTEMS:
        try:
            _SYSTEMS[key] = NativeSystem(scenario)
        except Exception:   # (NotNative, a bad archive, ...): the master runs it, and says why
            _SYSTEMS[key] = None
    system = _SYSTEMS[key]
    if system is None:
        return None
    try:
        done = system.run(scenario, run, ctx["window"])
    except Exception:   # whatever went wrong here, the master runs it (and says what)
        _SYSTEMS[key] = None
        system.close()
        return None
    if done is None:
        return None
    error, figures, t_end = done
    row = {"run": run.index, "key": run.key, **run.values}
    return engine.finish_row(row, figures, error, t_end, ctx, t0)


def _key(scenario, fmu_set):
    """What makes one system with its FMUs, record and master options (a worker keeps one
    native system each)."""
    return (str(scenario.system), fmu_set, tuple(scenario.record),
            repr(sorted(scenario.master_options().items())))


def drop_native():
    """Free this process's native systems (engine.drop_cache: tests)."""
    for system in _SYSTEMS.values():
        if system is not None:
            system.close()
    _SYSTEMS.clear()


engine.DROPS.append(drop_native)


def _fetch_order(lines, infos):
    """The fetched outputs of the C host, in its order ("comp.var"): per component, the
    sources of the link lines, then the record lines, each value reference once
    (fmi2_host.c fetch_pos)."""
    names = {c: {v.vr: n for n, v in info.variables.items()} for c, info in infos.items()}
    seen, order = {}, {}
    for line in lines:
        f = line.split()
        if f and f[0] in ("fmu", "fmu3"):
            seen[f[1]], order[f[1]] = set(), []
    for line in lines:
        f = line.split()
        if f and f[0] in ("link", "record"):
            comp, vr = (f[3], int(f[4])) if f[0] == "link" else (f[1], int(f[2]))
            if vr not in seen[comp]:
                seen[comp].add(vr)
                order[comp].append(f"{comp}.{names[comp][vr]}")
    return [n for comp in order for n in order[comp]]


def figure_layout(columns):
    """fltrack.studies.results.vehicle_series's choice of columns, as record positions
    (a column's position less one: "time" is first) for fmi2_batch.c's BatchFigures;
    NotNative where the figures would be a note or an error there."""
    import numpy as np

    from .native import Figures
    from ..studies.results import Results, commands
    res = Results.of(columns, np.zeros((1, len(columns))), "results.csv")
    pos = {c: i - 1 for i, c in enumerate(columns)}

    def vec(name):   # Results.vector's elements of the first component recording name
        comps = res.components_with(name)
        if not comps:
            return None
        base, k = f"{comps[0]}.{name}", 1
        while f"{base}[{k + 1}]" in pos:
            k += 1
        missing = [f"{base}[{i}]" for i in range(1, k + 1) if f"{base}[{i}]" not in pos]
        if missing:
            raise NotNative(f"{missing[0]} not recorded")
        return [pos[f"{base}[{i}]"] for i in range(1, k + 1)]

    fig = Figures()
    fig.dim, fig.thrust, fig.ntorque = 0, -1, 0
    fig.target[0] = fig.ref[0] = -1
    o, target, ref = vec("o_world"), vec("target_pos"), vec("ref_pos")
    layout = {"y": False, "ref": False, "thrust": False, "torque": False}
    if o is not None:
        if len(o) > 3:
            raise NotNative("o_world has more than 3 elements")
        fig.dim = len(o)
        fig.o[:len(o)] = o
        for name, v in (("target", target), ("ref", ref)):
            if v is not None:
                if len(v) < len(o):
                    raise NotNative(f"{name} has fewer elements than o_world")
                getattr(fig, name)[:len(o)] = v[:len(o)]
                layout["y" if name == "target" else "ref"] = True
    found = commands(res)
    if found:
        _, _, force, torque = found
        if force and len(force) == 1 and force[0].endswith(".thrust"):
            fig.thrust = pos[force[0]]
            layout["thrust"] = True
        if torque:
            if len(torque) > 3:
                raise NotNative("more than 3 torque elements")
            fig.ntorque = len(torque)
            fig.torque[:len(torque)] = [pos[c] for c in torque]
            layout["torque"] = True
    return fig, layout


class NativeSystem:
    """One system's FMUs in the native loop (fltrack.toolchains.native.Batch), its plan,
    figures layout and the master's names of what it fetches."""

    def __init__(self, scenario):
        from ..master import CoSimulation
        from . import c_host
        from .native import Batch, scratch
        opts = scenario.master_options()
        if (opts.get("isolate") or opts.get("feedthrough") != "declared"
                or opts.get("measure_feedthrough") or opts.get("component_options")):
            raise NotNative("master options the C host does not have")
        sim = CoSimulation(scenario.system, scenario.parameter_sets(), scenario.record, **opts)
        if sim.kind != "fmu":
            raise NotNative("in-process cores")
        c_host.refuse_unsupported(sim, "the native loop", NotNative, kinds=("cs2", "cs3"))
        self.sim = sim
        work = Path(os.path.join(str(scratch()), f"plan-{len(_SYSTEMS)}"))
        work.mkdir(parents=True, exist_ok=True)
        try:
            lines = c_host.plan_lines(sim, scenario.experiment, work / "unzipped")
        except c_host.CHostError as exc:
            raise NotNative(str(exc)) from None
        plan = work / "plan.txt"
        plan.write_text("\n".join(lines) + "\n")
        if c_host.auto_setup(plan) != "none":
            raise NotNative("an FMU embeds Python")
        cp = sim.coupling
        self.order = {n: i for i, n in enumerate(cp.order)}
        c_names = _fetch_order(lines, sim.infos)
        self.names = [f"{n}.{v}" for n in cp.order for v in cp.fetch[n]]
        if sorted(c_names) != sorted(self.names) or len(set(c_names)) != len(c_names):
            raise NotNative("the C host fetches other outputs than the master")
        self.perm = [c_names.index(n) for n in self.names]
        columns = ["time"] + [f"{c}.{v}" for c, v in cp.record]
        self.figures, self.layout = figure_layout(columns)
        self._templates = {}
        self.batch = Batch(plan)

    def close(self):
        self.batch.close()

    def _params(self, scenario, run):
        """[(component index, kind, vr, value)] of the run's parameters, as the master sets
        them (cp.parameters, through c_host's plan lines); the master's check once per
        set of swept names, then the run's values put in place (Real ones); None: the
        master's check refused them (the master run says why)."""
        import math
        from .c_host import param_line
        swept = {k: v for k, v in run.params.items()}
        key = (tuple(map(str, scenario.parameter_files)),
               tuple(sorted((k, repr(v)) for k, v in scenario.overrides.items()
                            if k not in swept)),
               tuple(sorted(swept)))
        tmpl = self._templates.get(key)
        fast = tmpl is not None and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in swept.values())
        if not fast:
            try:
                self.sim.set_parameters(scenario.parameter_sets())
            except MasterError:
                return None
            params, slots = [], {}
            for comp, ps in self.sim.coupling.parameters.items():
                for var, p in ps.items():
                    f = param_line(comp, var, self.sim.infos[comp], p).split()
                    kind = f[2][0]
                    value = {"r": float, "i": int}.get(kind, lambda s: s == "true")(f[4])
                    if kind == "r":
                        slots[f"{comp}.{var}"] = len(params)
                    params.append((self.order[comp], kind, int(f[3]), value))
            if all(k in slots for k in swept):
                self._templates[key] = (params, slots)
            return params
        params, slots = tmpl
        params = list(params)
        for k, v in swept.items():
            c, kind, vr, _ = params[slots[k]]
            params[slots[k]] = (c, kind, vr, float(v))
        return params

    def run(self, scenario, run, window):
        """(error, figures, t_end) of one run, or None for the master to run it."""
        from ..master import ALGORITHMS
        from .native import DIVERGED, OK
        from ..studies.metrics import rounded
        from ..studies.results import NO_REF_NOTE
        ex = scenario.experiment
        if ALGORITHMS.get(ex.algorithm) != "gauss-seidel" or getattr(ex, "adaptive", False):
            return None
        try:
            _, every = ex.check()
        except MasterError:
            return None
        params = self._params(scenario, run)
        if params is None:
            return None
        self.batch.experiment(float(ex.start), float(ex.stop), float(ex.step), every)
        self.figures.last = float(window)
        code, res = self.batch.run(params, self.figures)
        self.last = res      # the figures unrounded (tests)
        if code not in (OK, DIVERGED):
            return None      # an FMU failed: the master runs it (its row, its message)
        error = None
        if code == DIVERGED:
            values, start = self.batch.fetched(), self.batch.start_values()
            try:
                Divergence(self.names, [start[j] for j in self.perm]).check(
                    [values[j] for j in self.perm], res.t_stop_row)
            except Diverged as exc:
                error = exc
            if error is None:
                return None
        if not res.rows >= 1:
            return error, {}, None
        lay = self.layout
        out = {}
        if lay["y"]:
            out["max_y_last"] = res.max_y_last
        if lay["ref"]:
            out["max_track_last"] = res.max_track_last
        if lay["thrust"]:
            out["peak_thrust"] = res.peak_thrust
        if lay["torque"]:
            out["peak_torque"] = res.peak_torque
        figures = rounded(out)
        if lay["y"] and not lay["ref"]:
            figures["notes"] = [NO_REF_NOTE]
        return error, figures, res.t_end

