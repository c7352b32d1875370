"""A run's headline figures computed while it steps, in memory that does not grow with the
run's length: the CSV is written and never read back for its summary.

:class:`RunMetrics` takes each row the master writes (``tap`` of ``CoSimulation.run`` /
``ModelExchange.run``: the same floats the CSV holds, which reads back exactly: repr) and
gathers them in blocks of :data:`BLOCK` rows (one preallocated array).  Each block goes through the same vectorised
per-row formulas as :func:`summary` and
:func:`fltrack.studies.run.formation_summary` (||y|| = ||o - target||, the shape error, the
minimum distance, the command peaks: each row's value depends on that row alone), and its
reductions are folded into running ones:

* maxima and minima over the whole run: ``np.maximum``/``np.minimum`` of the block's (exact
  in any grouping; a NaN propagates as in ``ndarray.max``);
* "over the last `last` seconds": the end time is known only when the run ends (an
  interrupted or diverged run ends early), so the blocks that may still fall into that
  window are kept and the older ones dropped: at most ``last / output interval`` rows plus
  one block, whatever the run's length;
* the final values, and the minimum after a fixed time.

:func:`summary` is this class over one block (a CSV read whole), so
the streamed figures equal the read-back ones bit for bit (tested against every scenario
kind).  Memory: ``benchmarks/bench_streaming.py`` (docs/benchmarks.md).
"""
import math

import numpy as np

#: rows gathered before a block is reduced (4096 rows x a few dozen columns: ~1 MB)
BLOCK = 4096
#: the tail window's tolerance: a row at t_end - last counts as in the window
TAIL_EPS = 1e-9


class _Acc:
    """The running reductions of one named per-row series."""

    __slots__ = ("max", "min", "final", "tail", "after", "sum")

    def __init__(self):
        self.max = self.min = self.final = None
        self.sum = 0.0         # the running sum (of a 0/1 series: a count of rows, exact)
        self.tail = []         # [(times, values)] of the blocks that may be in the window
        self.after = None      # (t0, running min of the rows with t >= t0)

    def add(self, t, v, last, after=None):
        bmax, bmin = v.max(), v.min()
        self.max = bmax if self.max is None else np.maximum(self.max, bmax)
        self.min = bmin if self.min is None else np.minimum(self.min, bmin)
        self.final = v[-1]
        self.sum += float(v.sum())
        self.tail.append((t, v))
        # a block whose every row lies before the window of the latest time can never be in
        # the window of the end time (the times only grow)
        while self.tail and self.tail[0][0][-1] < t[-1] - last - TAIL_EPS:
            self.tail.pop(0)
        if after is not None:
            m = t >= after
            if m.any():
                low = v[m].min()
                self.after = low if self.after is None else np.minimum(self.after, low)

    def tail_max(self, t_end, last):
        t = np.concatenate([b[0] for b in self.tail])
        v = np.concatenate([b[1] for b in self.tail])
        return v[t >= t_end - last - TAIL_EPS].max()


class RunMetrics:
    """The summary figures of a run from its rows (see the module docstring).

    columns: the CSV's header (``time`` first); last: the tail window [s]; limits: the
    actuator limits {applied column: [lo, hi]} (fltrack.studies.saturation.actuator_limits:
    the rows at a limit are counted).  :meth:`row`
    takes each row (a sequence of floats, copied), :meth:`figures` returns the dict
    ``summary()`` / ``formation_summary()`` return, or raises the KeyError/ValueError they
    raise for columns they cannot use."""

    def __init__(self, columns=None, last=10.0, block=BLOCK, path="results.csv", kind=None,
                 limits=None):
        self.columns = list(columns) if columns is not None else None
        self.last = float(last)
        self.block = int(block)
        self.path = path
        self.rows = 0
        self._arr, self._n = None, 0     # the block being filled, its rows
        self._acc = {}
        self._t_end = None
        self._kind = kind          # "formation" or "vehicle" (None: from the first block)
        self._error = None         # the KeyError/ValueError of the first block, raised later
        self._layout = None
        self.limits = dict(limits or {})

    # ------------------------------------------------------------------ feeding
    def begin(self, columns):
        """The CSV's header (fltrack.master.rows.RowWriter's tap protocol)."""
        self.columns = list(columns)

    def row(self, values):
        if self._arr is None:
            self._arr = np.empty((self.block, len(self.columns)))
        self._arr[self._n] = values
        self._n += 1
        if self._n == self.block:
            self._flush()

    def add_block(self, data):
        """Feed a (rows x columns) array at once (a CSV read whole: summary)."""
        self._flush()
        self._reduce(np.asarray(data, float).reshape(-1, len(self.columns)))

    def _flush(self):
        if self._n:
            data, self._n = self._arr[:self._n].copy(), 0
            self._reduce(data)

    def _reduce(self, data):
        if not len(data) or self._error is not None:
            self.rows += len(data)
            return
        from .results import Results
        block = Results.of(self.columns, data, self.path)
        self.rows += len(data)
        self._t_end = float(block.time[-1])
        try:
            series, after = self._series(block)
        except (KeyError, ValueError) as exc:
            self._error = exc
            return
        for name, v in series.items():
            self._acc.setdefault(name, _Acc()).add(block.time, v, self.last,
                                                   after.get(name))

    def _series(self, block):
        """{name: per-row values} of one block, and {name: t0} of the minima after t0."""
        from .results import agents_of
        if self._kind is None:
            self._kind = "formation" if len(agents_of(block)) > 1 else "vehicle"
        if self._kind == "formation":
            from .results import formation_metrics
            m = formation_metrics(block)
            self._layout = m["agents"]
            out = {"shape": m["shape"], "min_distance": m["min_distance"]}
            out.update({("y", a): m["y"][a] for a in m["agents"]})
            return out, {"min_distance": 5.0}
        from .results import vehicle_series
        out, self._layout = vehicle_series(block, self.limits)
        return out, {}

    @property
    def kind(self):
        """"formation" (several agents), "vehicle", or None before the first block."""
        self._flush()
        return self._kind

    # ------------------------------------------------------------------ the figures
    def figures(self):
        self._flush()
        if self._error is not None:
            raise self._error
        if not self.rows:
            raise ValueError(f"{self.path}: no row")
        if self._kind == "formation":
            return self._formation()
        from .results import vehicle_figures
        return vehicle_figures(self, self._layout)

    def acc(self, name):
        return self._acc[name]

    def tail_max(self, name):
        return self._acc[name].tail_max(self._t_end, self.last)

    def _formation(self):
        acc = self._acc
        agents = self._layout
        after = acc["min_distance"].after
        return {"agents": agents,
                "max_shape_error": float(acc["shape"].max),
                "max_shape_error_last_10s": float(self.tail_max("shape")),
                "max_agent_norm_y_last_10s": float(max(self.tail_max(("y", a))
                                                       for a in agents)),
                "min_distance": float(acc["min_distance"].min),
                "min_distance_after_5s": float(after) if after is not None else None}


def rounded(out: dict) -> dict:
    """The figures as summary.json keeps them: floats to 12 digits (a non-finite one as is)."""
    return {k: (round(v, 12) if isinstance(v, float) and math.isfinite(v) else v)
            for k, v in out.items()}


#: the unit and meaning of each headline figure (summary.json), by key; the windowed ones
#: by their prefix (the key names the window: max_norm_y_last_10s)
FIGURES = {
    "start": ("s", "start time of the experiment"),
    "stop": ("s", "stop time of the experiment"),
    "step": ("s", "communication step (the first one of an adaptive step)"),
    "steps": ("1", "communication steps (or solver output points) taken"),
    "wall_time_s": ("s", "wall-clock time of the stepping"),
    "load_time_s": ("s", "wall-clock time of loading and instantiating the FMUs"),
    "real_time_factor": ("1", "simulated time reached over wall_time_s"),
    "t_end": ("s", "time of the last row written"),
    "rows": ("1", "rows written to results.csv"),
    "max_norm_y_last_": ("m", "max of ||y|| = ||o - target|| over the last window of the run"),
    "max_norm_y": ("m", "max of ||y|| = ||o - target|| over the whole run"),
    "final_norm_y": ("m", "||y|| at the last row"),
    "max_norm_oA_minus_or_last_": ("m", "max of ||o_A - o_r|| (vehicle to the exosystem's "
                                        "reference point) over the last window"),
    "final_norm_oA_minus_or": ("m", "||o_A - o_r|| at the last row"),
    "peak_thrust": ("N", "max |thrust| of the first component recording the thrust and the "
                         "torque (the controller: the commanded thrust)"),
    "min_thrust": ("N", "min thrust recorded"),
    "peak_force": ("N", "max |force component| recorded"),
    "peak_force_norm": ("N", "max ||force|| recorded"),
    "peak_torque": ("N.m", "max |torque component| recorded"),
    "peak_torque_norm": ("N.m", "max ||torque|| recorded"),
    "peak_thrust_applied": ("N", "max |applied thrust| (the plant's thrust_applied: the "
                                 "command, saturated if the actuator limits are on)"),
    "min_thrust_applied": ("N", "min applied thrust (the plant's thrust_applied)"),
    "peak_force_applied": ("N", "max |applied force component| (the plant's *_applied "
                                "output: the command, saturated if the limits are on)"),
    "peak_torque_applied": ("N.m", "max |applied torque component| (the plant's "
                                   "torque_applied*: the command, saturated if the limits "
                                   "are on)"),
    "rows_at_limit": ("1", "rows of results.csv where an applied command sits on its "
                           "actuator limit (actuator_limits)"),
    "rows_beyond_limit": ("1", "rows of results.csv where a command lies beyond its actuator "
                               "limit (the plant clips it; without anti-windup, windup)"),
    "max_shape_error": ("m", "formation: max over the run of the largest agent's deviation "
                             "from its place in the formation"),
    "max_shape_error_last_10s": ("m", "formation: the same over the last 10 s"),
    "max_agent_norm_y_last_10s": ("m", "formation: max ||y|| of any agent over the last 10 s"),
    "min_distance": ("m", "formation: smallest distance between two vehicles"),
    "min_distance_after_5s": ("m", "formation: the same after t = 5 s"),
}


def figure_units(figures: dict) -> dict:
    """{key: {"unit", "description"}} of the numeric headline figures in figures."""
    out = {}
    for key, value in figures.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        known = FIGURES.get(key) or next((v for k, v in FIGURES.items()
                                          if k.endswith("_") and key.startswith(k)), None)
        if known:
            out[key] = {"unit": known[0], "description": known[1]}
    return out


def summary(results, last=10.0, limits=None):
    """Headline figures of a vehicle's run: max ||y|| over the last `last` seconds, peak
    force (a thrust: peak and minimum) and torque, final errors; with limits (the actuator
    limits, {applied column: [lo, hi]}) the rows at and beyond a limit.  The figures a run
    streams while it steps (fltrack.studies.metrics.RunMetrics), here over the rows of a
    file read whole: one code for both."""
    m = RunMetrics(results.columns, last=last, path=results.path.name, kind="vehicle",
                   limits=limits)
    m.add_block(results.data)
    return rounded(m.figures())
