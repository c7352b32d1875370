"""The data behind the Theorem 1 maps (maps.py draws them): the sweep's result table
(:func:`read_table`), power-law fits, divergence boundaries, and the roles of the table's
columns (which are swept axes, which random, how each is labelled); numpy and csv only."""
import csv
import math
import warnings
from pathlib import Path

import numpy as np


#: the columns after the swept quantities, in the engine's order
RESULT_COLUMNS = ("status", "reason", "max_y_last", "max_track_last", "peak_thrust",
                  "peak_torque", "t_end", "wall_s", "worker")
STATUSES = ("converged", "bounded", "diverged", "error")
#: the runs that did not diverge (a boundary separates them from the diverged ones)
STAYED = ("converged", "bounded")
POLE, STEP = "controller.pole", "experiment.step"
#: axis labels of the derived and experiment axes (the others from the interface contract)
LABELS = {POLE: "pole p of $(s + p)^5$ [1/s]", STEP: "communication step h [s]",
          "mass_ratio": "mass ratio: the scale of the scenario's plant.M [-]",
          "experiment.algorithm": "master algorithm"}


class MapError(ValueError):
    """A result table the maps cannot read (names the file and what is wrong)."""


# ------------------------------------------------------------------------ the table
class Table:
    """A result table as columns: ``t["controller.pole"]`` is a float array, ``t["status"]``
    a str array; ``axes`` are the swept quantities (the columns between key and status)."""

    def __init__(self, columns: dict, path=None):
        self.path = Path(path) if path else None
        self.columns = {k: as_array(v) for k, v in columns.items()}
        names = list(self.columns)
        missing = [c for c in ("status", "max_y_last") if c not in names]
        if missing:
            raise MapError(f"{self.where}: no column {', '.join(missing)} (not a sweep's "
                           "result table)")
        start = names.index("key") + 1 if "key" in names else (1 if names[0] == "run" else 0)
        self.axes = names[start:names.index("status")]
        self.n = len(self.columns["status"])

    @property
    def where(self):
        return str(self.path) if self.path else "the result table"

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns

    def numeric(self, name):
        a = self.columns[name]
        return a if a.dtype.kind == "f" else None

    def values(self, name):
        """The distinct values of a column, sorted."""
        return sorted(set(self.columns[name].tolist()))

    def select(self, mask):
        t = Table.__new__(Table)
        t.path, t.axes = self.path, self.axes
        t.columns = {k: v[mask] for k, v in self.columns.items()}
        t.n = int(np.count_nonzero(mask))
        return t


def as_array(values):
    values = list(values) if not isinstance(values, np.ndarray) else values
    try:
        return np.array([math.nan if v in ("", None) else float(v) for v in values], float)
    except (TypeError, ValueError):
        return np.array(["" if v is None else str(v) for v in values], dtype=object)


def read_table(path) -> Table:
    """runs.csv or runs.parquet (a folder: its runs.csv, which the engine appends to as runs
    finish, else its runs.parquet, written at the end).  A last row cut short (a sweep
    killed mid-write) is dropped with a warning, as the engine's resume does; a bad row
    elsewhere is a MapError naming the line."""
    path = Path(path)
    if path.is_dir():
        pq, cs = path / "runs.parquet", path / "runs.csv"
        path = cs if cs.is_file() or not pq.is_file() else pq
    if not path.is_file():
        raise MapError(f"{path}: no result table (runs.csv or runs.parquet) there")
    if path.suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise MapError(f"{path}: reading Parquet needs pyarrow (pip install "
                           "'fltrack[parquet]'), or point at runs.csv") from None
        return Table(pq.read_table(path).to_pydict(), path)
    text = path.read_text()
    lines = text.splitlines()
    if not lines:
        raise MapError(f"{path}: empty file (no header)")
    header = next(csv.reader(lines[:1]))
    rows = list(csv.reader(lines[1:]))
    if rows and (not text.endswith(("\n", "\r")) or len(rows[-1]) != len(header)):
        warnings.warn(f"{path}: line {len(lines)} is an incomplete row: ignored", stacklevel=2)
        rows = rows[:-1]
    for k, row in enumerate(rows):
        if len(row) != len(header):
            raise MapError(f"{path}, line {k + 2}: {len(row)} fields, the header has {len(header)}")
    return Table({h: [r[i] for r in rows] for i, h in enumerate(header)}, path)


# ------------------------------------------------------------------- fit, boundary
def fit_power_law(x, y):
    """Least squares of log y = log C + k log x: {"exponent", "stderr", "C", "n"} (stderr
    from the residuals, n - 2 degrees of freedom: nan for two points; None below two
    distinct x).  Non-positive or non-finite points are left out."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = np.log(x[ok]), np.log(y[ok])
    if len(np.unique(x)) < 2:
        return None
    A = np.stack([np.ones_like(x), x], axis=1)
    (c, k), *_ = np.linalg.lstsq(A, y, rcond=None)
    n = len(x)
    if n > 2:
        s2 = float(np.sum((y - A @ [c, k]) ** 2)) / (n - 2)
        se = math.sqrt(s2 / float(np.sum((x - x.mean()) ** 2)))
    else:
        se = math.nan
    return {"exponent": float(k), "stderr": se, "C": float(math.exp(c)), "n": int(n)}


def boundary(x, y, ok):
    """Where the status changes along x, for each distinct y: a list (sorted by y) of
    {"y", "transitions": [(x_before, x_after, "lost" | "regained")]}: "lost" between the last
    run that stayed bounded and the next that did not, "regained" the other way (runs at the
    same x with different outcomes count as not ok).  A plain stability limit is one "lost"
    transition per y; none means every run at that y stayed (or none did)."""
    x, y, ok = np.asarray(x, float), np.asarray(y, float), np.asarray(ok, bool)
    out = []
    for yv in sorted(set(y[np.isfinite(y)].tolist())):
        at = y == yv
        xs = sorted(set(x[at & np.isfinite(x)].tolist()))
        good = [bool(ok[at & (x == xv)].all()) for xv in xs]
        tr = [(xs[i], xs[i + 1], "lost" if good[i] else "regained")
              for i in range(len(xs) - 1) if good[i] != good[i + 1]]
        out.append({"y": yv, "transitions": tr})
    return out


def limit(boundary_rows):
    """[(y, last stable x, first diverged x)] of a boundary whose rows lose stability once
    along x (None where a row never loses it); rows with any other pattern are left out."""
    out = []
    for row in boundary_rows:
        tr = row["transitions"]
        if not tr:
            out.append((row["y"], None, None))
        elif len(tr) == 1 and tr[0][2] == "lost":
            out.append((row["y"], tr[0][0], tr[0][1]))
    return out


# ---------------------------------------------------------------------- the roles
def spec_kinds(spec):
    """{column: kind} of the axes a parsed sweep spec declares (kind: "scale", "attitude",
    "offset", "random", "grid", ...), read defensively: {} without a spec."""
    kinds = {}
    for ax in getattr(spec, "axes", None) or ():
        name = getattr(ax, "name", None)
        kind = getattr(ax, "kind", None)
        if name:
            kinds[name] = str(kind or "")
            if getattr(ax, "distribution", None):
                kinds[name] = "random"
    return kinds


def roles(table, spec=None):
    """{role: column} for the roles the maps know: pole, step, mass_ratio, attitude,
    offset; and "random": [the random axes]."""
    kinds = spec_kinds(spec)
    found, random_axes = {}, []
    for name in table.axes:
        kind, low = kinds.get(name, ""), name.lower()
        if table.numeric(name) is None:
            continue
        if name == POLE:
            found["pole"] = name
        elif name == STEP:
            found["step"] = name
        elif kind == "attitude" or "attitude" in low or low.endswith("angle"):
            found.setdefault("attitude", name)
        elif kind == "offset" or "offset" in low:
            found.setdefault("offset", name)
        elif name == "mass_ratio" or (kind == "scale" and "mass" in low):
            found.setdefault("mass_ratio", name)
        if kind == "random" or (not kind and len(table.values(name)) == table.n and table.n > 12):
            random_axes.append(name)
    found["random"] = random_axes
    return found


def label(name):
    """An axis label with its unit: the maps' own names, else from the block's interface."""
    if name in LABELS:
        return LABELS[name]
    low = name.lower()
    if "attitude" in low or low.endswith("angle"):
        return f"initial attitude angle ({name}) [{'deg' if 'deg' in low else 'rad'}]"
    if "offset" in low:
        return f"initial offset ({name}) [m]"
    comp, _, var = name.partition(".")
    unit = ""
    try:
        from ...blocks import block
        unit = next(v.unit for v in block(comp).interface.variables
                    if v.name == var or v.name.split("[")[0] == var)
    except (LookupError, StopIteration):   # not a block's variable (a derived axis)
        pass
    return f"{name} [{unit}]" if unit else name
