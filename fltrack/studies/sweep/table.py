"""The result table of a sweep: ``runs.csv``, one whole row per run appended as runs finish
(:class:`fltrack.master.rows.RowWriter`: one write per row, a failed write cut back to the
last whole row), read back for a resume (a torn last row dropped), and ``runs.parquet``
(pyarrow, written whole through a temporary file and a rename).

Columns: ``run`` (the run's index in the sweep's order), ``key`` (the hash of its full
assignment, scenario and FMU set), one column per axis (named as in the file), then
:data:`RESULT_COLUMNS`.  Floats are written as their shortest round-trip repr, so a value
read back is the value written, bit for bit; an empty field is a figure a run does not have
(a run that stopped before its window, a system without a target).
"""
import csv
import math
import os
from pathlib import Path

from ...master.rows import RowWriter, write_error
from .spec import SweepError

#: status, reason, the figures [m, m, N, N m, s] and where and how long it ran
RESULT_COLUMNS = ("status", "reason", "max_y_last", "max_track_last", "peak_thrust",
                  "peak_torque", "t_end", "wall_s", "worker")
STATUSES = ("converged", "bounded", "diverged", "error")
NUMERIC = ("max_y_last", "max_track_last", "peak_thrust", "peak_torque", "t_end", "wall_s")


def columns_of(sweep) -> list:
    return ["run", "key"] + sweep.columns + list(RESULT_COLUMNS)


def row_values(columns, row: dict) -> list:
    """A run's row (column -> value) as the list written (None -> empty field)."""
    return ["" if row.get(c) is None else row[c] for c in columns]


def read_table(path, columns):
    """(rows as {column: text}, byte length of the whole rows) of an existing runs.csv; a
    last row without its line end or with too few fields (a sweep killed mid-write) is not
    counted.  SweepError if its header is not columns."""
    data = Path(path).read_bytes()
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines(keepends=True)
    if not lines:
        return [], 0
    header = next(csv.reader([lines[0]]))
    if header != list(columns):
        raise SweepError(f"{path}: its columns ({', '.join(header)}) are not this sweep's "
                         f"({', '.join(columns)})")
    rows, size = [], len(lines[0].encode())
    for line in lines[1:]:
        if not line.endswith(("\n", "\r")):
            break
        fields = next(csv.reader([line]), [])
        if len(fields) != len(columns):
            break
        rows.append(dict(zip(columns, fields)))
        size += len(line.encode())
    return rows, size


class Table:
    """runs.csv of one sweep: the rows already there (a resume) and the writer of new ones."""

    def __init__(self, folder, sweep, resume: bool):
        self.path = Path(folder) / "runs.csv"
        self.columns = columns_of(sweep)
        self.done = {}   # run index -> row (texts) already in the file
        if resume and self.path.exists():
            rows, size = read_table(self.path, self.columns)
            if size != self.path.stat().st_size:   # a torn last row: cut it off
                try:
                    os.truncate(self.path, size)
                except OSError as exc:
                    raise write_error(self.path, exc) from None
                self.torn = True
            else:
                self.torn = False
            self.done = {int(r["run"]): r for r in rows}
            self.writer = RowWriter(self.path, self.columns, append=size > 0)
            if size == 0:
                self.writer.close()
                self.writer = RowWriter(self.path, self.columns)
        else:
            self.torn = False
            self.writer = RowWriter(self.path, self.columns)
        self.written = 0

    def finished(self, run) -> bool:
        """Whether runs.csv holds this run's row (same index and key)."""
        r = self.done.get(run.index)
        return r is not None and r["key"] == run.key

    def add(self, row: dict):
        self.writer.row(row_values(self.columns, row), timed=False)
        self.written += 1

    def close(self):
        self.writer.close()


def write_parquet(csv_path, parquet_path, sweep):
    """runs.parquet from runs.csv (pyarrow; a temporary file renamed over the old one):
    integers for run, floats for the figures and numeric axes (null where empty), strings
    for the rest."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SweepError("--format parquet needs pyarrow: pip install 'fltrack[parquet]'") \
            from None
    columns = columns_of(sweep)
    rows, _ = read_table(csv_path, columns)
    numeric_axes = {a.name for a in sweep.axes if "experiment.algorithm" not in a.targets}

    def col(name):
        vals = [r[name] for r in rows]
        if name == "run":
            return pa.array([int(v) for v in vals], pa.int64())
        if name in NUMERIC or name in numeric_axes:
            return pa.array([float(v) if v != "" else None for v in vals], pa.float64())
        return pa.array(vals, pa.string())

    table = pa.table({c: col(c) for c in columns})
    tmp = Path(parquet_path).with_name(Path(parquet_path).name + ".part")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, parquet_path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise write_error(parquet_path, exc) from None


def finite(v) -> bool:
    return v is not None and math.isfinite(v)
