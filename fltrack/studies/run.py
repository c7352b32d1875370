"""One scenario run, as ``fltrack run`` does it: the co-simulation (or, with
model_exchange=True, the coupled model exchange) of a scenario into a folder with
results.csv, summary.json (the run's settings, its status and headline figures), the plots,
for an adaptive step adaptive_steps.csv, and on an error error.txt (the rows so far are
kept).  The folder is locked for the run (fltrack.studies.output: a second run on it is
refused, naming the holder); it is touched only once the run has passed every check (the
master is built first: :func:`prepare`), and earlier outputs it replaces are kept until
its first row (``replace``).

summary.json's "status" is "completed", "terminated" (an FMU asked to end the simulation:
fltrack.master.errors.Terminated; "terminated" holds the component, the time, how it asked
and the FMU's last logged message, and every completed row is kept), "error", "diverged"
(states or exchanged signals exploded: fltrack.master.rows.Divergence) or "interrupted"
(SIGINT/SIGTERM/SIGHUP: fltrack.master.interrupts); "error" holds the message of a failure.
A signal after the FMUs are freed (while the summary's figures are computed or the plots
drawn) stops that at once: the status is then "interrupted" too, with "completed" saying
whether the run had reached its stop time (its results.csv is then whole) and the plots of
the folder removed -- the status always matches the exit status 128 + signal.  A second
signal marks summary.json "interrupted" at once (no figures, no plots) and exits.  With
the experiment's terminate = "error" (``fltrack run --terminate-is-error``) a termination
is an error (status "error")."""
import json
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..master import CoSimulation, MasterError, MeExperiment, Result
from ..master.interrupts import Interrupted, pending, prompt, received, second_signal_cleanup
from ..master.jacobian import IMPLICIT, check_jacobian
from ..master.rows import Diverged
from .metrics import RunMetrics, rounded
from .output import locked, refuse_if_in_use, reserve, set_aside, settle, write_text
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
    #: the run ended before its first row and the earlier results it was to replace were
    #: put back (its own files were removed: its error is in result.error only)
    restored: bool = False


def run_scenario(scenario: Scenario, out: str | Path, *, model_exchange: bool = False,
                 me_options: dict | None = None, instances: str = "fmu", plots: bool = True,
                 gif: bool = True, progress: Callable | None = None,
                 log: Callable[[str], None] = lambda line: None,
                 replace: tuple = ()) -> RunReport:
    """Run a scenario into the folder out (see the module docstring).

    me_options: method, rtol, atol, max_step, jacobian of the coupled model exchange (None or missing:
    :data:`ME_DEFAULTS`); instances: "fmu" or "core" (co-simulation only); log(line)
    receives the lines ``fltrack run`` prints.  replace: the names of an earlier run's
    outputs in out that this run replaces (``fltrack run --force``): they are set aside
    (fltrack.studies.output.set_aside) and dropped once the run has written a row, or put
    back if it ends before its first row (RunReport.restored)."""
    out = Path(out)
    # every check of the run (its experiment, the system, its parameters, the record and
    # coupling options) before the folder is touched: a refusal leaves it as it was
    if model_exchange:
        me_experiment(scenario.experiment, me_options).check()
    else:
        scenario.experiment.check()
    refuse_if_in_use(out)
    prepared = prepare(scenario, model_exchange, me_options, instances)
    _check_size(scenario, out, model_exchange, me_options, prepared[0])
    with locked(out, log) as lock:
        earlier = set_aside(out, replace, log)
        if earlier or (out / "results.csv").exists():
            log(f"  replacing the results of an earlier run in {out}")
        # summary.json and error.txt take their room now: a run that fills the disk can
        # still say why it stopped; a run killed outright (SIGKILL) leaves these words
        started = lock.read_text().strip()
        # what a second signal's summary.json says (_run adds what it learns)
        hurry = {"scenario": scenario.name, "system": str(scenario.system),
                 "start": scenario.experiment.start, "stop": scenario.experiment.stop,
                 "status": "interrupted", "run": started, "completed": False}
        try:
            reserve(out / "summary.json", json.dumps({"scenario": scenario.name,
                                                      "status": "running", "run": started}),
                    SUMMARY_ROOM)
            reserve(out / "error.txt", f"the run did not finish and could not say why "
                                       f"(killed?): {started}\n", ERROR_ROOM)
            with second_signal_cleanup(lambda say: _mark_interrupted(out, hurry, say)):
                report = _run(scenario, out, model_exchange, me_options, instances, plots, gif,
                              progress, log, prepared, hurry)
        except BaseException:
            settle(out, earlier, replace, log)
            raise
        if report.result.error is None:
            (out / "error.txt").unlink(missing_ok=True)
        report.restored = settle(out, earlier, replace, log)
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
    return MeExperiment(ex.start, ex.stop, ex.output_interval or ex.step, **chosen,
                        max_values=ex.max_values)


def _check_size(scenario, out, model_exchange, me_options, sim):
    """The run's CSV against the free disk (or max_values) and its step against the time
    resolution (fltrack.master.output_size), before the folder is touched (the masters check
    again when they start)."""
    from ..master.output_size import check_output_size, check_time_resolution
    ex = scenario.experiment
    columns = 1 + len(sim.coupling.record)
    folder = next((p for p in (out, *out.parents) if p.is_dir()), Path("."))
    if model_exchange:
        rows = me_experiment(ex, me_options).check() + 1
    else:
        rows = ex.rows()
    check_output_size(folder / "results.csv", rows, columns, ex.max_values)
    if not model_exchange and not ex.adaptive:    # in the co-simulation master's order
        check_time_resolution(ex.start, ex.stop, ex.step)


def _mark_interrupted(out, hurry, say):
    """The second signal's cleanup (fltrack.master.interrupts): summary.json "interrupted"
    with what is known without reading results.csv, error.txt saying so."""
    text = (f"interrupted ({', then '.join(received())}): stopped at once on the second "
            "signal, without the summary's figures or plots; results.csv keeps every whole row "
            "written" + (" (the run had reached its stop time)" if hurry.get("completed") else ""))
    say(f"  marking {out / 'summary.json'} interrupted")
    quiet = lambda line: None  # noqa: E731
    write_text(out / "summary.json", json.dumps({**hurry, "status": "interrupted",
                                                 "error": text}, indent=2) + "\n", quiet)
    write_text(out / "error.txt", text + "\n", quiet)


def reached(result, ex) -> float:
    """The time a run reached: its stop time if it completed, else the time of the error or
    termination that ended it (else its last row's, else its start)."""
    if result.completed:
        return ex.stop
    end = result.error if result.error is not None else result.terminated
    t = getattr(end, "time", None)
    if t is None:
        t = result.time
    return ex.start if t is None else t


def prepare(scenario, model_exchange=False, me_options=None, instances="fmu"):
    """The run's master, built (which checks the system file, the parameters, the record
    and the coupling and component options: MasterError) before anything is written:
    (master, the header lines it reports, the stepping scheme)."""
    from ..master.variants import me_variant
    ex = scenario.experiment
    if model_exchange:
        mex = me_experiment(ex, me_options)
        notes = []
        from ..master import ModelExchange   # (scipy's solvers: loaded for ME runs only)
        sim = ModelExchange(me_variant(scenario.system_def(), notes), scenario.parameter_sets(),
                            scenario.record, **scenario.master_options(model_exchange=True))
        scheme = f"model exchange ({mex.method}, rtol {mex.rtol:g}, atol {mex.atol:g})"
        if mex.method in IMPLICIT:
            scheme += f", Jacobian: {check_jacobian(mex.jacobian, mex.method)}"
        lines = [f"system {scenario.system}, {scheme}, t = {ex.start:g} .. {ex.stop:g} s"] + notes
        if scenario.coupling.get("isolate") or any(c.get("isolate")
                                                   for c in scenario.components.values()):
            lines.append("note: isolation applies to co-simulation; the coupled model exchange "
                         "runs the FMUs in this process")
        cp = sim.coupling
        lines += cp.extension_notes + cp.feedthrough_notes + [
            f"algebraic loop {{{', '.join(loop)}}}: solved at every right-hand side"
            for loop in cp.loops] + [f"warning: {w}" for w in cp.warnings]
        return sim, lines, scheme
    scheme = step_scheme(ex)
    lines = [f"system {scenario.system}, {scheme}, t = {ex.start:g} .. {ex.stop:g} s, "
             f"instances: {instances}"]
    sim = CoSimulation(scenario.system, scenario.parameter_sets(), scenario.record,
                       instances=instances, **scenario.master_options())
    if instances == "fmu":
        by_path = {}
        for c in sim.system.components:
            by_path.setdefault(c.path, []).append(c.name)
        lines.append("FMUs: " + "; ".join(f"{p} ({', '.join(n)})" for p, n in by_path.items()))
    return sim, lines + header_lines(sim), scheme


def _run(scenario, out, model_exchange, me_options, instances, plots, gif, progress, log,
         prepared, hurry=None):
    ex = scenario.experiment
    oi = ex.output_interval or ex.step
    if not model_exchange and not ex.adaptive and oi > ex.stop - ex.start:
        log(f"  note: the output interval {oi:g} s is longer than the run "
            f"({ex.stop - ex.start:g} s): rows at the start and the stop time only "
            "(--output-interval sets it)")
    csv_path = out / "results.csv"
    # the headline figures, computed from each row as it is written (never a re-read)
    metrics = RunMetrics(last=10.0, path=csv_path.name)
    sim, lines, scheme = prepared
    for line in lines:
        log(f"  {line}")
    limits = _limits(sim, scenario, metrics)
    if model_exchange:
        result = sim.run(me_experiment(ex, me_options), csv_path, progress, tap=metrics)
    else:
        result = sim.run(ex, csv_path, progress, tap=metrics)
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
            # of the time reached (an unfinished run's is not stop / wall)
            "real_time_factor": round((reached(result, ex) - ex.start)
                                      / max(result.wall_time, 1e-9), 2),
            "instances": "fmu" if model_exchange else instances, "completed": result.completed,
            "steps": result.steps, "wall_time_s": round(result.wall_time, 4),
            "load_time_s": round(result.load_time, 4),
            "status": "terminated" if result.error is None and result.terminated is not None
            else status_of(result.error)}
    if result.terminated is not None:
        info["terminated"] = result.terminated.as_dict()
    if sim.coupling.extensions:   # optional extensions some FMU lacks (master/optional.py)
        info["extensions"] = sim.coupling.extensions
    if limits:   # the actuator limits in force: {applied output: [lo, hi]}
        info["actuator_limits"] = limits
    if sim.coupling.undriven:     # inputs nothing drives that a block reads (master/undriven.py)
        info["undriven_inputs"] = sim.coupling.undriven
    if sim.coupling.warnings:     # what the wiring check let pass with a warning
        info["warnings"] = list(sim.coupling.warnings)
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
    if hurry is not None:
        hurry.update(info)
    since = _time.time()
    try:   # the FMUs are freed: a signal stops the figures and plots at once
        with prompt(pending_too=result.error is None):
            _figures(result, info, metrics, csv_path, out, scenario, scheme, plots, gif,
                     report, log, limits, None if model_exchange or ex.adaptive else ex.step)
    except Interrupted as exc:
        _cut_short(exc, result, info, out, since, ex, report)
    for note in info.get("notes", []):
        log(f"  note: {note}")
    wrote = write_text(out / "summary.json", json.dumps(info, indent=2) + "\n", warn)
    if write_text(out / COLUMNS_FILE, json.dumps(columns_sidecar(sim, result.columns, info),
                                                 indent=1) + "\n", warn):
        report.files.append(out / COLUMNS_FILE)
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
    # the run's report (report.md, report.html: fltrack.studies.report), from the files above
    from .report import ReportError, write_report
    try:
        report.files += write_report(out, lambda path, text: write_text(path, text, warn))
    except (ReportError, OSError) as exc:   # summary.json not written (a full disk), a plot
        warn(f"warning: no report written: {exc}")  # unreadable: the run's results stand
    return report


#: beside results.csv: the unit and description of every column and of every headline figure
#: of summary.json (the CSV's header stays the plain names scripts read)
COLUMNS_FILE = "results.columns.json"


def columns_sidecar(sim, columns, info) -> dict:
    """{"columns": {column: {unit, description}}, "summary": {figure: {unit, description}}}
    from the FMUs' model descriptions (the master's ModelInfos) and metrics.FIGURES."""
    from .metrics import figure_units
    cols = {}
    for c in columns:
        if c == "time":
            cols[c] = {"unit": "s", "description": "simulation time"}
            continue
        comp, _, var = c.partition(".")
        v = sim.infos.get(comp).variables.get(var) if comp in sim.infos else None
        cols[c] = {"unit": (v.unit or "") if v else "",
                   "description": (v.description or "") if v else ""}
    return {"results": "results.csv", "columns": cols, "summary": figure_units(info)}


def _figures(result, info, metrics, csv_path, out, scenario, scheme, plots, gif, report,
             log, limits, step):
    """The headline figures of summary.json (streamed while the run stepped: metrics) and
    the plots (after the run; they read the CSV)."""
    if result.rows < 2:
        return
    ex = scenario.experiment
    try:   # the headline figures the recorded columns allow
        figures = metrics.figures()
        formation = metrics.kind == "formation"
        info.update(rounded(figures) if not formation else figures)
        span = result.time - ex.start
        if span < metrics.last - 1e-9 and any("_last_" in k for k in figures):
            info.setdefault("notes", []).append(
                f"the run covers {span:g} s, less than the {metrics.last:g} s window of "
                "the *_last_* figures: they are over the whole run")
    except (KeyError, ValueError) as exc:   # a system this summary does not know
        info["summary_note"] = f"headline figures not computed: {exc}"
        formation, plots = False, False
    # the plots are a vehicle's (a system without one: rows and figures only); an
    # interrupted run skips them.  They read the CSV (matplotlib draws every point).
    columns = result.columns
    vehicle = plots and pending() is None and any(c.endswith(".o_world[1]") for c in columns)
    if vehicle and not any(".target_pos[" in c for c in columns):
        info.setdefault("notes", []).append("plots not drawn: no component records target_pos")
    elif vehicle:
        from .plots import plot_formation, plot_run, run_title
        title = run_title(scenario.name, scheme, scenario.overrides)
        _plot(lambda: (plot_formation(csv_path, out, title, gif=gif) if formation
                       else plot_run(csv_path, out, title, limits=limits, step=step,
                                     notes=info.setdefault("notes", []))), report, log)
        if not info["notes"]:
            del info["notes"]


def _cut_short(exc, result, info, out, since, ex, report):
    """A signal stopped the figures or the plots (see the module docstring): the status is
    "interrupted" (a run that had failed keeps its own error), the plots written since
    `since` (a time.time()) are removed, a note says what was skipped."""
    done = ("reached its stop time" if result.completed
            else f"ended at t = {reached(result, ex):.6g} s")
    drawn = [p for p in list(out.glob("*.png")) + list(out.glob("*.gif"))
             if p.stat().st_mtime >= since - 1.0]   # mtime: whole seconds on some systems
    for p in drawn:
        p.unlink(missing_ok=True)
    report.files = [f for f in report.files if f not in drawn]
    info.setdefault("notes", []).append(
        f"{exc} after the run {done}: the summary's figures and plots were not finished"
        + (f" ({len(drawn)} plot file(s) removed)" if drawn else ""))
    if result.error is None:
        result.error = Interrupted(exc.signum, where=f", after the run {done}")
        info["status"] = "interrupted"
        info["error"] = str(result.error)


def step_scheme(ex) -> str:
    """How a co-simulation experiment steps, as the header and the plots' titles say it:
    'gauss-seidel, h = 0.01 s' or 'gauss-seidel, adaptive step (tolerance 0.01, first
    0.01 s, 1e-05 .. 0.01 s)'."""
    if not ex.adaptive:
        return f"{ex.algorithm}, h = {ex.step:g} s"
    top = ex.step_max if ex.step_max is not None else (ex.output_interval or ex.step)
    return (f"{ex.algorithm}, adaptive step (tolerance {ex.tolerance:g}, first {ex.step:g} s, "
            f"{ex.step_min:g} .. {top:g} s)")
def _limits(sim, scenario, metrics):
    """The actuator limits in force in the run (fltrack.studies.saturation), given to the
    streamed figures (the rows at a limit) and returned for the plots."""
    from ..master.system import read_with_parameters
    from .saturation import actuator_limits
    _, params = read_with_parameters(sim.system, scenario.parameter_sets())
    metrics.limits = actuator_limits(sim.system, params, sim.infos)
    return metrics.limits


def _plot(make, report, log):
    """Make the plots (make() returns their paths); a failure to write them (a full disk)
    is a warning, not a lost run."""
    try:
        paths = make()
    except Interrupted:   # a signal while plotting: the run's status says so (_cut_short)
        raise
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


