"""One scenario run, as ``fltrack run`` does it: the co-simulation (or, with
model_exchange=True, the coupled model exchange) of a scenario into a folder with
results.csv, summary.json (the run's settings, its status and headline figures), the plots,
for an adaptive step adaptive_steps.csv, and on an error error.txt (the rows so far are
kept).  The folder is locked for the run (fltrack.studies.output: a second run on it is
refused, naming the holder).

summary.json's "status" is "completed", "terminated" (an FMU asked to end the simulation:
fltrack.master.errors.Terminated; "terminated" holds the component, the time, how it asked
and the FMU's last logged message, and every completed row is kept), "error", "diverged"
(states or exchanged signals exploded: fltrack.master.rows.Divergence) or "interrupted"
(SIGINT/SIGTERM: fltrack.master.interrupts); "error" holds the message of a failure.  With
the experiment's terminate = "error" (``fltrack run --terminate-is-error``) a termination
is an error (status "error")."""
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..master import CoSimulation, MasterError, MeExperiment, ModelExchange, Result
from ..master.interrupts import Interrupted, pending
from ..master.jacobian import IMPLICIT, check_jacobian
from ..master.rows import Diverged
from .output import locked, reserve, write_text
from .results import Results, summary
from .scenario import Scenario

#: the coupled model-exchange defaults of ``fltrack run --model-exchange``
ME_DEFAULTS = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-10, "max_step": math.inf,
               "jacobian": "auto"}


@dataclass
class RunReport:
    """What a run wrote: the master's Result, the summary.json contents, the files."""
    result: Result
    summary: dict
    files: list = field(default_factory=list)


def run_scenario(scenario: Scenario, out: str | Path, *, model_exchange: bool = False,
                 me_options: dict | None = None, instances: str = "fmu", plots: bool = True,
                 gif: bool = True, progress: Callable | None = None,
                 log: Callable[[str], None] = lambda line: None) -> RunReport:
    """Run a scenario into the folder out (see the module docstring).

    me_options: method, rtol, atol, max_step, jacobian of the coupled model exchange (None or missing:
    :data:`ME_DEFAULTS`); instances: "fmu" or "core" (co-simulation only); log(line)
    receives the lines ``fltrack run`` prints."""
    out = Path(out)
    # bad experiment settings are refused before anything is written (MasterError)
    if model_exchange:
        me_experiment(scenario.experiment, me_options).check()
    else:
        scenario.experiment.check()
    with locked(out, log) as lock:
        if (out / "results.csv").exists():
            log(f"  replacing the results of an earlier run in {out}")
        # summary.json and error.txt take their room now: a run that fills the disk can
        # still say why it stopped; a run killed outright (SIGKILL) leaves these words
        started = lock.read_text().strip()
        reserve(out / "summary.json", json.dumps({"scenario": scenario.name,
                                                  "status": "running", "run": started}),
                SUMMARY_ROOM)
        reserve(out / "error.txt", f"the run did not finish and could not say why (killed?): "
                                   f"{started}\n", ERROR_ROOM)
        report = _run(scenario, out, model_exchange, me_options, instances, plots, gif,
                      progress, log)
        if report.result.error is None:
            (out / "error.txt").unlink(missing_ok=True)
        return report


#: the room reserved for summary.json and error.txt before a run [bytes]: a quadrotor
#: run's summary is ~0.8 kB, a seven-agent formation's ~1.1 kB (measured); an error with
#: its FMU log a few hundred bytes (a longer one is written if the disk has room)
SUMMARY_ROOM, ERROR_ROOM = 8192, 4096


def status_of(error) -> str:
    """summary.json's status of a run's error (None: completed)."""
    if error is None:
        return "completed"
    return ("interrupted" if isinstance(error, Interrupted)
            else "diverged" if isinstance(error, Diverged) else "error")


def me_experiment(ex, me_options) -> MeExperiment:
    """The coupled model exchange's experiment of the co-simulation experiment ex with the
    solver options me_options (None or missing: ME_DEFAULTS; 0 stays 0: an error)."""
    given = me_options or {}
    chosen = {k: d if given.get(k) is None else given[k] for k, d in ME_DEFAULTS.items()}
    return MeExperiment(ex.start, ex.stop, ex.output_interval or ex.step, **chosen)


def _run(scenario, out, model_exchange, me_options, instances, plots, gif, progress, log):
    from ..master.variants import me_variant
    ex = scenario.experiment
    oi = ex.output_interval or ex.step
    if not model_exchange and not ex.adaptive and oi > ex.stop - ex.start:
        log(f"  note: the output interval {oi:g} s is longer than the run "
            f"({ex.stop - ex.start:g} s): rows at the start and the stop time only "
            "(--output-interval sets it)")
    csv_path = out / "results.csv"
    if model_exchange:
        mex = me_experiment(ex, me_options)
        notes = []
        sim = ModelExchange(me_variant(scenario.system_def(), notes), scenario.parameter_sets(),
                            scenario.record, **scenario.master_options(model_exchange=True))
        scheme = f"model exchange ({mex.method}, rtol {mex.rtol:g}, atol {mex.atol:g})"
        if mex.method in IMPLICIT:
            scheme += f", Jacobian: {check_jacobian(mex.jacobian, mex.method)}"
        log(f"  system {scenario.system}, {scheme}, t = {ex.start:g} .. {ex.stop:g} s")
        for n in notes:
            log(f"  {n}")
        if scenario.coupling.get("isolate") or any(c.get("isolate")
                                                   for c in scenario.components.values()):
            log("  note: isolation applies to co-simulation; the coupled model exchange runs "
                "the FMUs in this process")
        cp = sim.coupling
        for line in cp.extension_notes + cp.feedthrough_notes + [
                f"algebraic loop {{{', '.join(loop)}}}: solved at every right-hand side"
                for loop in cp.loops] + [f"warning: {w}" for w in cp.warnings]:
            log(f"  {line}")
        result = sim.run(mex, csv_path, progress)
    else:
        scheme = step_scheme(ex)
        log(f"  system {scenario.system}, {scheme}, "
            f"t = {ex.start:g} .. {ex.stop:g} s, instances: {instances}")
        sim = CoSimulation(scenario.system, scenario.parameter_sets(), scenario.record,
                           instances=instances, **scenario.master_options())
        if instances == "fmu":
            by_path = {}
            for c in sim.system.components:
                by_path.setdefault(c.path, []).append(c.name)
            log("  FMUs: " + "; ".join(f"{p} ({', '.join(n)})" for p, n in by_path.items()))
        for line in header_lines(sim):
            log(f"  {line}")
        result = sim.run(ex, csv_path, progress)
        for line in (result.stats or {}).get("feedthrough", {}).get("measured", []):
            log(f"  feedthrough measured at initialization: {line}")
    if result.terminated is not None and ex.terminate == "error":
        result.error = result.terminated
    info = {"scenario": scenario.name, "system": str(scenario.system),
            "parameter_sets": [str(f) for f in scenario.parameter_files],
            "overrides": dict(scenario.overrides), "start": ex.start, "stop": ex.stop,
            "algorithm": "model exchange" if model_exchange else ex.algorithm,
            "step": None if model_exchange else ex.step,
            # fixed step: False; adaptive: its settings (and, below, what it did)
            "adaptive": False if model_exchange or not ex.adaptive else {
                "first_step": ex.step, "tolerance": ex.tolerance, "step_min": ex.step_min,
                "step_max": ex.step_max if ex.step_max is not None else
                ex.output_interval or ex.step},
            "real_time_factor": round((ex.stop - ex.start) / max(result.wall_time, 1e-9), 2),
            "instances": "fmu" if model_exchange else instances, "completed": result.completed,
            "steps": result.steps, "wall_time_s": round(result.wall_time, 4),
            "load_time_s": round(result.load_time, 4),
            "status": "terminated" if result.error is None and result.terminated is not None
            else status_of(result.error)}
    if result.terminated is not None:
        info["terminated"] = result.terminated.as_dict()
    if sim.coupling.extensions:   # optional extensions some FMU lacks (master/optional.py)
        info["extensions"] = sim.coupling.extensions
    info["fmus"] = {c.name: str(c.path) for c in sim.system.components} if (
        model_exchange or instances == "fmu") else None
    if result.error is not None:
        info["error"] = str(result.error)
    if model_exchange:
        info["solver"] = result.stats
    else:
        for key in ("algebraic_loops", "feedthrough"):
            if (result.stats or {}).get(key):
                info[key] = result.stats[key]
        info["components"] = {n: k for n, k in sim.kinds.items()}
        if sim.isolated:
            info["isolated"] = sorted(sim.isolated)
    report = RunReport(result, info)
    warn = lambda line: log(f"  {line}")  # noqa: E731
    if result.rows >= 2:
        from .plots import agents_of, formation_metrics, plot_formation, plot_run
        try:   # the headline figures the recorded columns allow
            res = Results(csv_path)
            formation = len(agents_of(res)) > 1
            info.update(formation_summary(formation_metrics(res), res.time) if formation
                        else summary(res))
        except (KeyError, ValueError) as exc:   # a system this summary does not know
            info["summary_note"] = f"headline figures not computed: {exc}"
            formation, plots = False, False
        # the plots are a vehicle's (a system without one: rows and figures only); an
        # interrupted run skips them
        vehicle = plots and pending() is None and res.components_with("o_world")
        if vehicle and not res.components_with("target_pos"):
            info.setdefault("notes", []).append(
                "plots not drawn: no component records target_pos")
        elif vehicle:
            title = f"{scenario.name} ({scheme})"
            _plot(lambda: (plot_formation(csv_path, out, title, gif=gif) if formation
                           else plot_run(csv_path, out, title)), report, log)
    for note in info.get("notes", []):
        log(f"  note: {note}")
    wrote = write_text(out / "summary.json", json.dumps(info, indent=2) + "\n", warn)
    if result.error is None:   # a failed run's files are reported with its error (fltrack run)
        if result.terminated is not None:
            log(f"  ended: {result.terminated.reason}" + (
                f": {result.terminated.message}" if result.terminated.message else ""))
        rows = f"{result.rows} rows" if result.rows else "the header only: no row was reached"
        log(f"  wrote {csv_path} ({rows})" + (f" and {out / 'summary.json'}" if wrote else ""))
    report.files += [csv_path, out / "summary.json"]
    if result.stats and "accepted" in result.stats and not model_exchange:
        st = result.stats
        info["adaptive"] = {**(info["adaptive"] or {}), **{
            k: st[k] for k in ("accepted", "rejected", "failed", "h_min_used", "h_max_used")}}
        write_text(out / "adaptive_steps.csv", "time,step\n" + "".join(
            f"{t!r},{h!r}\n" for t, h in st["steps"]), warn)
        write_text(out / "summary.json", json.dumps(info, indent=2) + "\n", warn)
        report.files.append(out / "adaptive_steps.csv")
    if result.error is not None:
        if write_text(out / "error.txt", str(result.error) + "\n", warn):
            report.files.append(out / "error.txt")
    return report


def step_scheme(ex) -> str:
    """How a co-simulation experiment steps, as the header and the plots' titles say it:
    'gauss-seidel, h = 0.01 s' or 'gauss-seidel, adaptive step (tolerance 0.01, first
    0.01 s, 1e-05 .. 0.01 s)'."""
    if not ex.adaptive:
        return f"{ex.algorithm}, h = {ex.step:g} s"
    top = ex.step_max if ex.step_max is not None else (ex.output_interval or ex.step)
    return (f"{ex.algorithm}, adaptive step (tolerance {ex.tolerance:g}, first {ex.step:g} s, "
            f"{ex.step_min:g} .. {top:g} s)")
def _plot(make, report, log):
    """Make the plots (make() returns their paths); a failure to write them (a full disk)
    is a warning, not a lost run."""
    try:
        paths = make()
    except (OSError, MasterError) as exc:
        log(f"  warning: plots not written: {exc}")
        return
    for p in paths:
        log(f"  wrote {p}")
    report.files += paths


KIND_NAMES = {"cs2": "FMI 2.0 Co-Simulation", "cs3": "FMI 3.0 Co-Simulation",
              "me": "Model Exchange, integrated by the master", "core": "in-process core"}


def header_lines(sim) -> list[str]:
    """What a co-simulation run says before it starts beyond the system and the step: how
    each component is stepped (where not all alike), where the feedthrough information comes
    from, the algebraic loops and how they are solved, unit warnings."""
    out = []
    kinds = sim.kinds
    if len(set(kinds.values())) > 1 or set(kinds.values()) - {"cs2", "core"}:
        for name, kind in kinds.items():
            extra = ""
            if kind == "me":
                o = sim.solver_options[name]
                extra = f" ({o.method}, rtol {o.rtol:g}, atol {o.atol:g})"
            out.append(f"{name}: {KIND_NAMES[kind]}{extra}")
    cp = sim.coupling
    out += cp.extension_notes
    how = {"declared": "as declared by the model descriptions",
           "measured": "as measured at initialization"}[sim.feedthrough]
    out.append(f"feedthrough: {how}" + (f"; {'; '.join(cp.feedthrough_notes)}"
                                        if cp.feedthrough_notes else ""))
    for loop in cp.loops:
        o = sim.loop_options
        out.append(f"algebraic loop {{{', '.join(loop)}}}: solved at every communication point "
                   f"({o.method}, tolerance {o.tolerance:g}, at most {o.max_iterations} "
                   "iterations)")
    out += [f"warning: {w}" for w in cp.warnings]
    if sim.isolated:
        from ..master.isolation import DEFAULT_CALL_TIMEOUT
        timeouts = sorted({DEFAULT_CALL_TIMEOUT if t is None else t
                           for t in sim.isolated.values()})
        who = ("every FMU" if len(sim.isolated) == len(kinds)
               else ", ".join(sorted(sim.isolated)))
        out.append(f"isolation: {who} in a worker process of its own (call timeout "
                   f"{', '.join(f'{t:g}' for t in timeouts)} s)")
    return out


def formation_summary(m: dict, t, last: float = 10.0) -> dict:
    """Headline figures of a formation run from plots.formation_metrics."""
    tail = t >= t[-1] - last - 1e-9
    return {"agents": m["agents"],
            "max_shape_error": float(m["shape"].max()),
            "max_shape_error_last_10s": float(m["shape"][tail].max()),
            "max_agent_norm_y_last_10s": float(max(m["y"][a][tail].max() for a in m["agents"])),
            "min_distance": float(m["min_distance"].min()),
            "min_distance_after_5s": float(m["min_distance"][t >= 5.0].min()) if (t >= 5.0).any()
            else None}
