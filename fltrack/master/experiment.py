"""Experiments and results: what a run is asked to do (start, stop, step or solver,
output interval), checked before anything is loaded, and what it reports back; the
progress throttle the masters share."""
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path

from .errors import MasterError

ALGORITHMS = {"gs": "gauss-seidel", "gauss-seidel": "gauss-seidel", "jacobi": "jacobi"}
#: the scipy solvers of the coupled model-exchange master
METHODS = ("DOP853", "Radau", "RK45", "BDF", "LSODA")


#: the values of Experiment.terminate
TERMINATE = ("end", "error")


@dataclass
class Experiment:
    """start, stop, communication step, output interval, algorithm; with adaptive=True the
    step is only the first one and adapts (step doubling) to keep the local coupling error
    of every connected signal below tolerance (absolute and relative), between step_min and
    step_max (default: the output interval), the output times always hit exactly."""
    start: float = 0.0
    stop: float = 1.0
    step: float = 0.01
    output_interval: float | None = None
    algorithm: str = "gauss-seidel"
    adaptive: bool = False
    tolerance: float = 1e-3
    step_min: float = 1e-5
    step_max: float | None = None
    #: what an FMU's request to end the simulation is (errors.Terminated): "end" (the run
    #: ends there normally, status "terminated", exit 0) or "error" (status "error", exit 1)
    terminate: str = "end"
    #: the bound on results.csv's rows x columns (None: what the output folder's free disk
    #: holds; fltrack.master.output_size)
    max_values: float | None = None

    def rows(self) -> int:
        """The rows of results.csv a whole run writes: the start, every output interval, and
        the stop time when it is not at one (a fixed step; an adaptive run's estimate)."""
        n_steps, every = self.check()
        return n_steps // every + 1 + (1 if n_steps % every else 0)

    def check(self) -> tuple[int, int]:
        """(number of steps, steps per output row), or MasterError naming what is wrong."""
        if self.terminate not in TERMINATE:
            raise MasterError(f"experiment: terminate = {self.terminate!r}; choose "
                              + " or ".join(map(repr, TERMINATE)))
        _representable(self, ("start", "stop", "step", "output_interval", "tolerance",
                              "step_min", "step_max"))
        for name in ("start", "stop", "step"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MasterError(f"experiment: {name} = {v!r} is not a finite number")
        if not self.step > 0.0:
            raise MasterError(f"experiment: communication step must be > 0 s, got {self.step!r}")
        if not self.stop > self.start:
            raise MasterError(f"experiment: stop time {self.stop!r} must be after start time "
                              f"{self.start!r}")
        if self.adaptive:
            return self._check_adaptive()
        n = (self.stop - self.start) / self.step
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise MasterError(f"experiment: stop - start = {self.stop - self.start!r} s is not a "
                              f"multiple of the step {self.step!r} s")
        oi = self.output_interval if self.output_interval is not None else self.step
        if not (isinstance(oi, (int, float)) and oi > 0.0 and math.isfinite(oi)):
            raise MasterError(f"experiment: output interval must be a finite number > 0 s, "
                              f"got {oi!r}")
        k = oi / self.step
        if abs(k - round(k)) > 1e-6 * max(1.0, k) or round(k) < 1:
            raise MasterError(f"experiment: output interval {oi!r} s is not a multiple of the "
                              f"step {self.step!r} s")
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"experiment: unknown algorithm {self.algorithm!r}; choose "
                              "gauss-seidel (gs) or jacobi")
        return int(round(n)), int(round(k))

    def _check_adaptive(self):
        oi = self.output_interval
        if not (isinstance(oi, (int, float)) and oi > 0.0 and math.isfinite(oi)):
            raise MasterError("experiment: an adaptive step needs a finite output interval > 0 s")
        n = (self.stop - self.start) / oi
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise MasterError(f"experiment: stop - start is not a multiple of the output "
                              f"interval {oi!r} s")
        if not self.tolerance > 0.0:
            raise MasterError(f"experiment: tolerance must be > 0, got {self.tolerance!r}")
        hmax = self.step_max if self.step_max is not None else oi
        if not 0.0 < self.step_min <= self.step <= hmax:
            raise MasterError(f"experiment: need 0 < step_min ({self.step_min!r}) <= step "
                              f"({self.step!r}) <= step_max ({hmax!r})")
        if self.algorithm not in ALGORITHMS:
            raise MasterError(f"experiment: unknown algorithm {self.algorithm!r}")
        return int(round(n)), 1


@dataclass
class Result:
    """What a run did: its CSV and columns, rows written and the last time written,
    whether it reached the stop time, wall and load seconds, steps taken, the error that
    stopped it (None if it completed) and master-specific statistics."""
    csv_path: Path
    columns: list
    rows: int
    time: float            # last time written
    completed: bool
    wall_time: float
    load_time: float
    steps: int
    error: MasterError | None = None
    stats: dict | None = None
    #: an FMU asked to end the simulation (errors.Terminated): the run ended there normally,
    #: its rows kept; error stays None (unless the caller makes a termination an error)
    terminated: MasterError | None = None


@dataclass
class MeExperiment:
    """A coupled model-exchange run: start, stop, output interval, the scipy solver
    (:data:`METHODS`), its tolerances and largest step, and for an implicit method where
    its Jacobian comes from (``fltrack.master.jacobian.JACOBIANS``: "auto" -- the FMUs'
    directional derivatives through the chain rule --, "fmu", "component-fd", "fd")."""
    start: float = 0.0
    stop: float = 1.0
    output_interval: float = 0.01
    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-10
    max_step: float = math.inf
    jacobian: str = "auto"
    #: the bound on results.csv's rows x columns (fltrack.master.output_size)
    max_values: float | None = None

    def check(self) -> int:
        """The number of output intervals (the last one ends at the stop time, shorter if
        the stop time is not a multiple of the output interval), or MasterError naming what
        is wrong."""
        _representable(self, ("start", "stop", "output_interval", "rtol", "atol", "max_step"))
        for name in ("start", "stop", "output_interval", "rtol", "atol"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MasterError(f"experiment: {name} = {v!r} is not a finite number")
        if not self.stop > self.start:
            raise MasterError(f"experiment: stop time {self.stop!r} must be after start time "
                              f"{self.start!r}")
        if not self.output_interval > 0:
            raise MasterError(f"experiment: output interval must be > 0 s, got "
                              f"{self.output_interval!r}")
        n = (self.stop - self.start) / self.output_interval
        # a stop time between two output times gets its own last row
        n_out = int(round(n)) if abs(n - round(n)) <= 1e-6 * max(1.0, n) else math.ceil(n)
        if not (self.rtol > 0 and self.atol > 0):
            raise MasterError(f"experiment: tolerances must be > 0 (rtol {self.rtol!r}, "
                              f"atol {self.atol!r})")
        if not self.max_step > 0:
            raise MasterError(f"experiment: max_step must be > 0, got {self.max_step!r}")
        if self.method not in METHODS:
            raise MasterError(f"experiment: unknown method {self.method!r}; choose one of "
                              + ", ".join(METHODS))
        from .jacobian import check_jacobian
        check_jacobian(self.jacobian, self.method)
        return n_out


def _representable(ex, names):
    """MasterError for a setting given as an integer too large for a float (a 400-digit
    stop time: float() of it overflows), before any arithmetic on it."""
    from .typed_io import REAL_MAX, shown
    for name in names:
        v = getattr(ex, name, None)
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) > REAL_MAX:
            raise MasterError(f"experiment: {name} = {shown(v)} is not a finite number (beyond "
                              f"{REAL_MAX:.6g})")


class Progress:
    """Throttles a progress callback progress(t, stop, wall seconds): at most once a second
    while running (report(t)), and once at the end (report.done(t))."""

    def __init__(self, callback, stop):
        self.callback, self.stop = callback, stop
        self.wall0 = _time.perf_counter()
        self.next = self.wall0 + 1.0

    def __call__(self, t):
        if self.callback is not None:
            now = _time.perf_counter()
            if now >= self.next:
                self.next = now + 1.0
                self.callback(t, self.stop, now - self.wall0)

    def done(self, t):
        if self.callback is not None:
            self.callback(t, self.stop, _time.perf_counter() - self.wall0)
