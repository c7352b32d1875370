"""Writing results.csv so that it always ends on a whole row, and telling a diverged run
from a result.

:class:`RowWriter` writes each row with one unbuffered write (so every row is on disk, or in
the page cache, as soon as it is made: a crash or a kill keeps every row written) and, when
a write fails (ENOSPC: disk full, EROFS: read-only, EFBIG: a file-size limit, EIO), cuts the
file back to its last whole row and raises a MasterError naming the file, the failure and
the time.  The bytes are those of ``csv.writer`` (repr of each float, CRLF line ends).

:class:`Divergence` is the check that a run has exploded.  A value v of a signal whose
magnitude at the start was s is taken to have diverged when |v| > max(1, s) / eps
(eps = 2.2e-16, the double's rounding unit: about 4.5e15 max(1, s)).  Beyond that the start
value, and anything of the size of the start values (the SI-scaled quantities of a
physical run), is below the rounding error of v: no digit of v depends on the initial
condition any more, so v is the product of an unstable recursion, not a result.  A NaN or
an infinity is reported the same way.
"""
import csv
import errno
import io
import os
import sys
from pathlib import Path

from .errors import MasterError

EPS = sys.float_info.epsilon


class Diverged(MasterError):
    """A run whose states or exchanged signals exploded (see :class:`Divergence`)."""


class WriteError(MasterError):
    """A results file or output folder that cannot be written (disk full, read-only,
    file-size limit): the command line's exit status is 1 even before the run starts."""
    exit_code = 1


def _why(exc: OSError) -> str:
    name = errno.errorcode.get(exc.errno, "")
    extra = {errno.ENOSPC: "the disk is full", errno.EROFS: "read-only file system",
             errno.EFBIG: "file too large: a file-size limit (ulimit -f) was reached",
             errno.EDQUOT: "disk quota exceeded", errno.EACCES: "permission denied"}
    text = extra.get(exc.errno, exc.strerror or str(exc))
    return f"{text} ({name})" if name else text


def write_error(path, exc: OSError, t=None, rows=None) -> WriteError:
    """The MasterError of a failed write of path (t: the time of the row being written)."""
    at = f" at t = {t:.6g} s" if t is not None else ""
    kept = ""
    if rows is not None:
        kept = (f"; the {rows} whole row(s) written before are kept" if rows
                else "; no row was written")
    return WriteError(f"cannot write {path}{at}: {_why(exc)}{kept}", time=t)


#: the types whose csv field is their repr, unquoted (a row of only these is joined directly)
_PLAIN = frozenset((float, int, bool))


class RowWriter:
    """results.csv: the header, then one whole row per :meth:`row` (see the module)."""

    def __init__(self, path, columns, append=False, tap=None):
        """append: add rows to a file that ends on a whole row (its header written before:
        a resumed sweep's table) instead of starting it anew; tap: an object told the columns
        (tap.begin(columns)) and each row once it is written (tap.row(values)): the run's
        streaming figures (fltrack.studies.metrics.RunMetrics)."""
        self.path = Path(path)
        self._tap = tap
        if tap is not None:
            tap.begin(list(columns))
        self.rows = 0
        self.size = 0
        self._buf = io.StringIO()
        self._csv = csv.writer(self._buf)
        flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if append else os.O_TRUNC)
        try:
            self._fd = os.open(self.path, flags, 0o666)
        except OSError as exc:
            raise write_error(self.path, exc) from None
        if append:
            self.size = os.lseek(self._fd, 0, os.SEEK_END)
        else:
            self._put(columns, None, header=True)

    def _put(self, values, t, header=False):
        if not header and _PLAIN.issuperset(map(type, values)):
            # numbers only: what the csv module writes for them (repr of a float, an int,
            # a bool; no quoting), joined directly, a third faster on a row of floats
            text = ",".join(map(repr, values)) + "\r\n"
        else:
            buf = self._buf
            buf.seek(0)
            buf.truncate()
            self._csv.writerow(values)
            text = buf.getvalue()
        data = memoryview(text.encode())
        whole = len(data)
        try:
            while data:
                data = data[os.write(self._fd, data):]
        except OSError as exc:
            try:
                os.ftruncate(self._fd, self.size)  # back to the last whole row
            except OSError:
                pass
            raise write_error(self.path, exc, t, None if header else self.rows) from None
        self.size += whole   # (the file's end: every byte written, no seek asked)

    def row(self, values, timed=True):
        """Write one row (values[0] is the time, named in a write error unless not timed)."""
        self._put(values, values[0] if timed else None)
        self.rows += 1
        if self._tap is not None:
            self._tap.row(values)

    def close(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Divergence:
    """The divergence check of a set of named signals, scaled by their values at the start
    (see the module docstring).  check(values, t) raises :class:`Diverged`."""

    def __init__(self, names, start_values):
        self.names = list(names)
        self.start = [float(v) for v in start_values]
        self.limits = [max(1.0, abs(v)) / EPS for v in self.start]
        self._lowest = min(self.limits, default=float("inf"))

    def check(self, values, t):
        for v, lim in zip(values, self.limits):
            if not abs(v) <= lim:
                self._fail(values, t)

    def check_buffers(self, buffers, t):
        """check() of the values of several sequences in turn (the components' output
        buffers), quick where nothing is near a limit: the largest magnitude within the
        smallest limit and the sum finite (a NaN or an infinity makes it NaN or infinite,
        whatever max() makes of a NaN) pass without a per-value comparison."""
        big, total = 0.0, 0.0
        for b in buffers:
            if len(b):
                big = max(big, max(map(abs, b)))
                total += sum(b)
        if not (big <= self._lowest and total - total == 0.0):
            self.check([v for b in buffers for v in b], t)

    def _fail(self, values, t):
        for name, v, s, lim in zip(self.names, values, self.start, self.limits):
            if not abs(v) <= lim:
                if v != v or abs(v) == float("inf"):
                    what = f"{name} = {v!r} is not finite"
                else:
                    what = (f"{name} = {v:.6g} exceeds max(1, |{s:.6g}|) / eps = {lim:.3g} "
                            "(its start value is below the rounding unit of this one)")
                raise Diverged(f"the run diverged at t = {t:.6g} s: {what}; the step is "
                               "beyond the stable range, or the system itself is unstable",
                               variable=name, time=t)
