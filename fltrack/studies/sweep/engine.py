"""Running a sweep on Dask distributed: :func:`run_sweep` (``fltrack sweep``) and the
per-worker runner :func:`run_one`.

* **Where.**  A ``distributed.LocalCluster`` by default (process workers, one thread each:
  pythonfmu FMUs hold the GIL; n_workers = ``workers`` or the CPU count), or the scheduler at
  ``scheduler`` (``tcp://host:8786``: an existing ``dask scheduler`` with ``dask worker`` s,
  each with fltrack and the FMUs installed at the same paths).  Nothing else distributes.
* **FMU reuse.**  Each worker process keeps one loaded co-simulation per system (cache keyed
  by the system file, the FMU set and the master options); between runs its FMUs are reset
  (fmi2Reset / fmi3Reset: ``CoSimulation(keep_loaded=True)``) and given the next run's
  parameters -- not unpacked and loaded again.  A run that leaves an FMU unable to reset
  frees it and the next run loads it again.
* **Rows.**  Only this process writes runs.csv: a row per finished run, as it arrives
  (:mod:`.table`; runs go to the workers in chunks of about CHUNK_S of work, so the rows
  of a chunk arrive together).  A run that fails is a row with its status and reason; the sweep goes
  on.  A worker killed mid-run: Dask runs that run again elsewhere, and its row is written
  once (one future, one result).  A lost scheduler: a named error, the rows kept, exit 1.
* **Interrupts.**  SIGINT / SIGTERM (:mod:`fltrack.master.interrupts`) stop the
  submitting; runs in flight are dropped (a resume redoes them), the cluster is closed,
  sweep.json says ``interrupted``, exit 130 / 143.
* **Resume.**  The same command on the same folder reads runs.csv (a torn last row is
  cut off) and runs only the runs without a row (matched by index and key).  Another sweep
  file on a folder with results is refused unless ``force``.
"""
import atexit
import json
import os
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path

from ...master import CoSimulation, MasterError
from ...master.interrupts import Interrupted, deferred, on_second, pending
from ...master.rows import Diverged
from ..output import fresh_folder, locked, refuse_if_in_use, write_text
from ..metrics import RunMetrics, rounded
from .preflight import check_runs
from .progress import SweepProgress
from .spec import SweepError, load_sweep, run_scenario_of
from .table import Table, finite, write_parquet

FORMATS = ("csv", "parquet")


class SchedulerLost(MasterError):
    """The Dask scheduler went away during the sweep (rows kept; exit status 1)."""
    exit_code = 1
OUTPUTS = ("runs.csv", "runs.parquet", "sweep.json")


# ----------------------------------------------------------------- the worker side

_SIMS = {}        # this process's loaded co-simulations (see the module docstring)
_TMP = []         # this process's folder for the runs' results.csv
#: what else drop_cache frees (the native runner's loaded systems: it adds its own)
DROPS = []


def _tmp_csv() -> Path:
    if not _TMP:
        _TMP.append(tempfile.mkdtemp(prefix="fltrack-sweep-"))
        atexit.register(shutil.rmtree, _TMP[0], True)
        on_second(lambda say: shutil.rmtree(_TMP[0], True))   # os._exit skips atexit
    return Path(_TMP[0]) / "results.csv"


def _cache_key(scenario, fmu_set):
    return (str(scenario.system), fmu_set, tuple(scenario.record),
            repr(sorted(scenario.master_options().items())))


def _simulation(scenario, fmu_set, reuse):
    """The co-simulation of a run's scenario: this process's loaded one (reuse), or a new one."""
    params = scenario.parameter_sets()
    if not reuse:
        return CoSimulation(scenario.system, params, scenario.record, **scenario.master_options())
    key = _cache_key(scenario, fmu_set)
    sim = _SIMS.get(key)
    if sim is None:
        sim = CoSimulation(scenario.system, params, scenario.record, keep_loaded=True,
                           **scenario.master_options())
        _SIMS[key] = sim
    else:
        sim.set_parameters(params)
    return sim


def drop_cache():
    """Free this process's loaded FMUs (tests; a worker frees them at exit)."""
    for sim in _SIMS.values():
        sim.close()
    _SIMS.clear()
    for drop in DROPS:
        drop()


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def run_one(ctx: dict, run, reuse: bool = True, csv_path=None) -> dict:
    """Run one run of a sweep in this process and return its row (column -> value).

    ctx: scenario, fmu_set, window, converged, bounded (see :func:`context`); reuse: the
    process's loaded FMUs (else loaded for this run and freed); csv_path: where the run's
    results.csv goes (default: a scratch file of this process, overwritten by each run)."""
    t0 = time.perf_counter()
    native = ctx.get("native")
    if native is not None and reuse and csv_path is None:
        # a system of C FMUs alone: the native loop (fltrack.toolchains.sweep_native)
        row = native(ctx, run, t0)
        if row is not None:
            return row
    row = {"run": run.index, "key": run.key, **run.values}
    csv_path = Path(csv_path) if csv_path is not None else _tmp_csv()
    result = None
    try:
        scenario = run_scenario_of(ctx["scenario"], run)
        sim = _simulation(scenario, ctx["fmu_set"], reuse)
        # a sweep's figures are a vehicle's (metrics.summary), streamed while it steps
        metrics = RunMetrics(last=ctx["window"], path=csv_path.name, kind="vehicle")
        result = sim.run(scenario.experiment, csv_path, tap=metrics)
        # a run an FMU ended early has no tracking figures over the whole window: its row
        # says so (status "error", the reason the request to end the simulation)
        error = result.error if result.error is not None else result.terminated
    except MasterError as exc:
        error = exc
    except Exception as exc:   # never a traceback for one run: its row says what happened
        error = MasterError(f"internal error: {type(exc).__name__}: {exc}")
        _SIMS.clear()          # whatever state that left is not reused
    figures = {}
    if result is not None and result.rows >= 1:
        try:
            figures = _figures(metrics, ctx["window"])
        except (KeyError, ValueError) as exc:
            figures = {"note": f"figures not computed: {exc}"}
    t_end = result.time if result is not None and result.rows else None
    return finish_row(row, figures, error, t_end, ctx, t0)


def finish_row(row, figures, error, t_end, ctx, t0) -> dict:
    """A run's row from its figures (:func:`_figures`), error (None if it completed) and
    last row's time: the master's runs and the native ones (fltrack.toolchains.sweep_native) alike."""
    row.update({k: figures.get(k) for k in ("max_y_last", "max_track_last", "peak_thrust",
                                             "peak_torque")})
    row["t_end"] = t_end
    row["status"], row["reason"] = classify(error, figures, ctx)
    if not row["reason"] and figures.get("notes"):   # e.g. max_track_last: no ref_pos recorded
        row["reason"] = "; ".join(figures["notes"])
    row["wall_s"] = round(time.perf_counter() - t0, 6)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _figures(metrics, window) -> dict:
    """The headline figures of results.py over the run's last window, streamed while the
    run stepped (fltrack.studies.metrics: the run's CSV is not read back)."""
    s = rounded(metrics.figures())
    out = {"max_y_last": s.get(f"max_norm_y_last_{window:g}s"),
           "max_track_last": s.get(f"max_norm_oA_minus_or_last_{window:g}s"),
           "peak_thrust": s.get("peak_thrust"), "peak_torque": s.get("peak_torque")}
    if s.get("notes"):      # a figure the recorded columns do not allow (metrics.summary)
        out["notes"] = s["notes"]
    return out


def classify(error, figures, ctx):
    """(status, reason) of a run: diverged for the master's divergence, a thrust that fell
    below f_min (the loop lost the flip: the law's singularity), a non-finite figure or a
    bound past ``bounded``; error for any other failure; else converged (max_y_last <=
    ``converged``) or bounded."""
    if error is not None:
        text = _one_line(error)
        if isinstance(error, Diverged):
            return "diverged", text
        # the controller's run-time errors (controller/quadrotor/core.py: THRUST_*; the compiled FMU
        # logs the same text): the thrust reached zero, or its state is not finite
        if "singular at f = 0" in text:
            return "diverged", f"singularity (the thrust reached zero: the loop lost the flip): {text}"
        # a state or a derivative that became non-finite (the plants' NONFINITE_TEXT, the ME
        # instance's check): the run exploded, whoever noticed it first
        if "is not finite" in text or "non-finite" in text:
            return "diverged", text
        return "error", text
    if "note" in figures:
        return "error", figures["note"]
    bad = [k for k in ("max_y_last", "max_track_last", "peak_thrust", "peak_torque")
           if figures.get(k) is not None and not finite(figures[k])]
    if bad:
        return "diverged", f"{bad[0]} = {figures[bad[0]]!r} is not finite"
    y = figures.get("max_y_last")
    if y is None:
        return "error", "the system records no target position (target_pos): no tracking bound"
    if y <= ctx["converged"]:
        return "converged", ""
    if y <= ctx["bounded"]:
        return "bounded", ""
    return "diverged", f"max_y_last = {y:.6g} m > bounded = {ctx['bounded']:g} m"


def context(sweep) -> dict:
    """What a worker needs of the sweep besides the run (small: sent with every task)."""
    return {"scenario": sweep.scenario, "fmu_set": sweep.fmu_set, "window": sweep.window,
            "converged": sweep.converged, "bounded": sweep.bounded,
            "native": getattr(sweep, "native", None)}


# ----------------------------------------------------------------- the client side

def _versions():
    import platform
    out = {"python": platform.python_version()}
    for mod in ("fltrack", "fmpy", "numpy", "dask", "distributed", "pyarrow"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "?")
        except ImportError:
            pass
    return out


def _check_folder(out, sweep, force):
    """Refuse another sweep's results in out (unless force: then they are removed); the
    same sweep's (sweep.json holds the same file text) are resumed."""
    refuse_if_in_use(out)
    same = False
    try:
        same = json.loads((out / "sweep.json").read_text()).get("text") == sweep.text
    except (OSError, ValueError):
        pass
    if not same or force:
        fresh_folder(out, OUTPUTS, force, "another sweep")


def _cluster(scheduler, workers):
    try:
        import dask  # noqa: F401
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("fltrack sweep runs on Dask distributed: pip install "
                         "'fltrack[sweep]'") from None
    import logging
    # the client's and the cluster's own log lines (reconnect attempts, closing workers, a
    # worker's heartbeat traceback when its scheduler has just closed) are not the user's:
    # the sweep says what happened in its own words (a failed task: its row's reason)
    _quiet(logging)
    if scheduler:
        try:
            return Client(scheduler, timeout=30), None
        except (OSError, TimeoutError) as exc:
            raise MasterError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL,
                           preload=["fltrack.studies.sweep.worker"])
    return Client(cluster), cluster


def _quiet(logging):
    """Dask's loggers (each configured with its own level) to CRITICAL only."""
    for name in ["distributed", "tornado"] + list(logging.root.manager.loggerDict):
        if name.startswith(("distributed", "tornado")):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def run_sweep(sweep_file, out_dir, *, scheduler=None, workers=None, fmt="csv", force=False,
              log=None, progress_every: float = 10.0, native=None) -> dict:
    """Run (or resume) the sweep of sweep_file into out_dir; returns the summary written to
    sweep.json (status completed | interrupted | error, counts).  Bad input raises
    SweepError before anything is written; a lost scheduler raises MasterError after the
    rows are kept (exit 1); an interrupt raises Interrupted (exit 130 / 143).  native: the
    worker's native runner, tried first for each run (run_one; ``fltrack sweep`` passes
    fltrack.toolchains.sweep_native.native_row), or None: every run through the master."""
    log = log or (lambda line: print(line, file=sys.stderr))
    if fmt not in FORMATS:
        raise SweepError(f"--format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise SweepError(f"--workers must be a whole number >= 1, not {workers!r}")
    sweep = load_sweep(sweep_file)
    check_runs(sweep)   # what a run's assignment would find, before the cluster and any line
    sweep.native = native
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise SweepError("--format parquet needs pyarrow: pip install "
                             "'fltrack[parquet]'") from None
    out = Path(out_dir)
    _check_folder(out, sweep, force)
    with deferred(), locked(out, log):
        return _run(sweep, out, scheduler, workers, fmt, log, progress_every)


def _run(sweep, out, scheduler, workers, fmt, log, progress_every):
    table = Table(out, sweep, resume=True)
    total = len(sweep.runs)
    todo = [r for r in sweep.runs if not table.finished(r)]
    failed0 = sum(1 for r in table.done.values() if r["status"] in ("error", "diverged"))
    info = {"sweep_file": str(sweep.path), "text": sweep.text, "scenario": sweep.scenario.name,
            "set": sweep.fmu_set, "runs": total, "samples": sweep.samples, "seed": sweep.seed,
            "window": sweep.window, "converged": sweep.converged, "bounded": sweep.bounded,
            "versions": _versions(), "status": "running"}
    meta = out / "sweep.json"

    def save(**extra):
        info.update(extra)
        write_text(meta, json.dumps(info, indent=2) + "\n")

    save()
    if table.torn:
        log(f"  note: {table.path} ended in a torn row (a sweep killed mid-write): removed")
    if len(todo) < total:
        log(f"  resuming: {total - len(todo)} of {total} runs already in {table.path}")
    log(f"sweep {sweep.path.name}: scenario {sweep.scenario.name} ({sweep.fmu_set} FMUs), "
        f"{total} runs, {len(todo)} to do")
    progress = SweepProgress(total, total - len(todo), failed0, every=progress_every)
    status, error = "completed", None
    client = cluster = None
    timing = {}
    t0 = time.perf_counter()
    try:
        if todo:
            client, cluster = _cluster(scheduler, workers)
            nw = len(client.scheduler_info(n_workers=-1).get("workers", {})) or 1
            where = scheduler or f"LocalCluster, {nw} process worker(s), 1 thread each"
            log(f"  on {where}")
            t1 = time.perf_counter()
            timing = {"workers": nw, "cluster_start_s": round(t1 - t0, 3)}
            _drive(client, sweep, todo, table, progress, 4 * max(nw, workers or 1))
            timing["runs_wall_s"] = round(time.perf_counter() - t1, 3)
    except Interrupted as exc:
        status, error = "interrupted", exc
    except MasterError as exc:
        status, error = "error", exc
    finally:
        table.close()
        if client is not None:
            _shutdown(client, cluster)
        progress.finish()
        if fmt == "parquet":
            try:
                write_parquet(table.path, out / "runs.parquet", sweep)
            except MasterError as exc:
                status, error = "error", error or exc
        counts = _counts(table.path, sweep)
        save(status=status, error=None if error is None else str(error), counts=counts,
             rows=sum(counts.values()), session={"runs": table.written, **timing})
    if error is not None:
        raise error
    return info


def _counts(path, sweep):
    from .table import STATUSES, columns_of, read_table
    rows, _ = read_table(path, columns_of(sweep))
    return {s: sum(1 for r in rows if r["status"] == s) for s in STATUSES}


def _shutdown(client, cluster):
    import contextlib
    import io
    import logging
    _quiet(logging)
    with contextlib.redirect_stderr(io.StringIO()):
        try:
            client.close(timeout=10)
        except Exception:
            pass
        if cluster is not None:
            try:
                cluster.close(timeout=10)
            except Exception:
                pass


def _drive(client, sweep, todo, table, progress, window):
    """Submit the runs (in chunks of about CHUNK_S of work each, :class:`_Chunks`; at most
    window tasks in flight), write each row as its task finishes; stop
    on a signal (Interrupted) or a lost scheduler (SchedulerLost)."""
    import asyncio

    import distributed.client as dc
    # what the client raises when the scheduler goes away: its comm closed (an OSError),
    # the futures cancelled ("scheduler-connection-lost")
    lost = (OSError, asyncio.CancelledError) + tuple(
        getattr(dc, n) for n in ("FuturesCancelledError", "FutureCancelledError")
        if hasattr(dc, n))
    try:
        _loop(client, sweep, todo, table, progress, window)
    except MasterError:
        raise
    except lost as exc:
        raise _lost(client, table, _one_line(exc).split(" Futures: ")[0]) from None


#: a task's work: runs go to the workers in chunks of about this many seconds (a task's own
#: cost -- scheduler, client, messages: milliseconds -- is then small against a native run's
#: ~10 ms), at most MAX_CHUNK runs
CHUNK_S = 1.0
MAX_CHUNK = 64


def run_many(ctx: dict, runs) -> list:
    """The rows of several runs in one task (:func:`run_one` each, in order)."""
    return [run_one(ctx, run) for run in runs]


class _Chunks:
    """How many runs go in the next task: one until rows say how long a run takes, then
    about CHUNK_S of work (at most MAX_CHUNK), never more than leaves each worker two
    tasks of what is left (the last ones spread over the workers)."""

    def __init__(self, workers):
        self.workers = max(1, workers)
        self.walls = []

    def seen(self, row):
        if isinstance(row.get("wall_s"), float):
            self.walls = self.walls[-63:] + [row["wall_s"]]

    def size(self, left):
        if not self.walls:
            return 1
        per_run = sorted(self.walls)[len(self.walls) // 2]
        k = int(CHUNK_S / max(per_run, 1e-4))
        return max(1, min(MAX_CHUNK, k, left // (2 * self.workers), left))


def _loop(client, sweep, todo, table, progress, window):
    from distributed import wait
    ctx = context(sweep)
    queue = list(reversed(todo))
    inflight = {}
    lost_since = None
    chunks = _Chunks(window // 4)
    singles = set()   # the runs of a task that failed as a whole: again, one per task

    def take(n):
        runs = [queue.pop()]
        while (len(runs) < n and queue and runs[0].index not in singles
               and queue[-1].index not in singles):
            runs.append(queue.pop())
        return runs

    while queue or inflight:
        while queue and len(inflight) < window:
            runs = take(chunks.size(len(queue)))
            fut = client.submit(run_many, ctx, runs, pure=False,
                                key=f"run-{runs[0].index}-{runs[0].key}-{len(runs)}")
            inflight[fut] = runs
        if pending() is not None:
            raise Interrupted(pending(), where=f": {table.written} run(s) finished in this "
                                               f"session are in {table.path}")
        try:
            done, _ = wait(list(inflight), timeout=0.5, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = ()
        settled = 0
        for fut in done:
            if fut.status == "finished":
                rows = fut.result()
            elif fut.status == "cancelled" or _scheduler_gone(client):
                raise _lost(client, table)
            elif fut.status == "error" and len(inflight[fut]) > 1:
                # which of its runs broke the task (a crash killing its worker) cannot be
                # told: each goes again in a task of its own, the others are no errors
                runs = inflight.pop(fut)
                singles.update(run.index for run in runs)
                queue.extend(reversed(runs))
                settled += 1
                continue
            elif fut.status == "error":   # the task itself failed (KilledWorker: its worker
                exc = fut.exception()     # died allowed-failures times while running it)
                rows = [{"run": run.index, "key": run.key, **run.values, "status": "error",
                         "reason": _one_line(f"{type(exc).__name__}: {exc}")}
                        for run in inflight[fut]]
            else:   # "lost": the worker holding its result died; the scheduler runs it again
                continue
            inflight.pop(fut)
            settled += 1
            for row in rows:
                chunks.seen(row)
                table.add(row)
                progress.update(row["status"] in ("error", "diverged"))
        if done and not settled:
            time.sleep(0.1)   # only lost futures: wait for their runs to be redone
        if not done:
            if _scheduler_gone(client):
                lost_since = lost_since or time.monotonic()
                if time.monotonic() - lost_since > 5.0:
                    raise _lost(client, table)
            else:
                lost_since = None


def _scheduler_gone(client) -> bool:
    return client.status in ("closed", "closing", "connecting", "failed")


def _lost(client, table, cause=None):
    address = client.scheduler.address if client.scheduler else "?"
    why = f" ({_one_line(cause)})" if cause is not None else ""
    return SchedulerLost(f"lost the Dask scheduler ({address}, client status {client.status})"
                         f"{why}: the sweep stopped; the {len(table.done) + table.written} "
                         f"finished run(s) are in {table.path}; run the same command again "
                         "to resume")

