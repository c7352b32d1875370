"""The bound on a run's results.csv (issue 23): rows x recorded variables, checked before
the file is created, so that a run that cannot finish (stop = 1e300, step = 1e-300: rows
until the disk is full) is refused before stepping instead of filling the disk.

By default the bound is the free room of the output folder's file system: the estimate of
the CSV's size, rows x columns x :data:`BYTES_PER_VALUE`, must fit in it.  An experiment's
``max_values`` (a scenario's ``[experiment] max_values``, ``fltrack run --max-values N``)
replaces that with a bound of its own on rows x columns (``inf``: none) -- for a disk that
is freed meanwhile, or values shorter than the estimate.  A disk that fills all the same is
the named ENOSPC error of fltrack.master.rows, the whole rows kept.  A communication step
below the resolution of the time (:func:`check_time_resolution`) is refused as well: that
run would step forever without the time moving.
"""
import math
import shutil
from pathlib import Path

from .errors import MasterError

#: the bytes of one recorded value in results.csv (csv.writer's repr of a double and its
#: comma): 18.8 measured over case (iii)'s 24 columns (202,818 rows, 91.5 MB); a constant
#: column ("0.0,") is 4, a full-precision double with an exponent 24
BYTES_PER_VALUE = 19


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def check_time_resolution(start: float, stop: float, step: float):
    """MasterError if the communication step is below the resolution of a double near the
    start or the stop time (t + step == t there: the time cannot advance, the run cannot
    finish -- step = 1e-300)."""
    for t in (start, stop):
        if t + step == t or t - step == t:
            raise MasterError(f"experiment: the step {step!r} s is below the resolution of a "
                              f"double at t = {t:g} s ({math.ulp(t):.3g} s): the time cannot "
                              "advance, the run cannot finish; refused before stepping")


def check_output_size(csv_path, rows: int, columns: int, max_values: float | None = None):
    """MasterError if rows x columns values exceed the bound (see the module docstring);
    rows counts the output rows of the run (the header aside)."""
    values = float(rows) * columns
    raise_it = "; raise the bound with [experiment] max_values = N or fltrack run --max-values N"
    what = (f"the run would write {rows:.4g} rows x {columns} columns = {values:.4g} values "
            "to results.csv")
    if max_values is not None:
        if isinstance(max_values, bool) or not isinstance(max_values, (int, float)) or not (
                max_values > 0):
            raise MasterError(f"experiment: max_values = {max_values!r}: the bound on rows x "
                              "columns must be a number > 0 (inf: no bound)")
        if values > max_values:
            raise MasterError(f"experiment: {what}, more than max_values = {max_values:.4g}: "
                              "refused before stepping (a longer output interval, a shorter "
                              f"run or fewer recorded variables write fewer){raise_it}")
        return
    folder = Path(csv_path).parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:   # the writer names what is wrong with the folder
        return
    need = values * BYTES_PER_VALUE
    if math.isfinite(need) and need <= free:
        return
    raise MasterError(f"experiment: {what}, about {_size(need)} at ~{BYTES_PER_VALUE} B a value, "
                      f"but {folder} has {_size(free)} free: the run cannot finish, refused "
                      "before stepping (a longer output interval, a shorter run, fewer recorded "
                      f"variables or another --out){raise_it}")
