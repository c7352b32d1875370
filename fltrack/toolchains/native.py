"""The plain C host as a library (``fltrack/toolchains/c/fmi2_batch.c``): many runs of one
plan in one process, their figures computed in C while they step (a sweep's native runs:
fltrack.studies.sweep.native).

:func:`library` compiles fmi2_batch.c (which includes fmi2_host.c whole: the host's own
plan reader, loading, exchange and stepping) with fmi3_shim.c into a shared library, once per
source text, compiler and flags: the result is kept in ``$FLTRACK_CACHE`` (default
``~/.cache/fltrack``) under ``native/<hash>/``, written atomically, so a sweep's workers
compile it at most once between them.  :class:`Batch` loads one copy of it per plan (the
host keeps its plan in static variables: a copy of the file is a separate library), reads
the plan and loads the FMUs once, and runs each parameter set with :meth:`Batch.run`.
"""
import atexit
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..blocks import data_dir
from .c_host import FMI3_SHIM_SOURCE, HOST_SOURCE, CHostError, fmi2_headers

BATCH_SOURCE = data_dir("c_host") / "fmi2_batch.c"
#: -ffp-contract=off: no fused multiply-add in the figures (numpy's rounding, step by step)
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-ffp-contract=off", "-fPIC",
         "-shared")
OK, FMI_ERROR, SETUP_ERROR, DIVERGED = 0, 1, 2, 3


class Figures(ctypes.Structure):
    """BatchFigures of fmi2_batch.c: positions among the plan's record lines, -1: none."""
    _fields_ = [("dim", ctypes.c_int), ("o", ctypes.c_int * 3), ("target", ctypes.c_int * 3),
                ("ref", ctypes.c_int * 3), ("thrust", ctypes.c_int), ("ntorque", ctypes.c_int),
                ("torque", ctypes.c_int * 3), ("last", ctypes.c_double)]


class BatchResult(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in
                ("t_end", "rows", "steps", "max_y_last", "max_track_last", "peak_thrust",
                 "peak_torque", "t_stop_row")]


def cache_dir() -> Path:
    return Path(os.environ.get("FLTRACK_CACHE") or Path.home() / ".cache" / "fltrack")


def library(cc="gcc") -> Path:
    """The compiled library (built now if this source text, compiler and flags have none)."""
    headers = fmi2_headers()
    h = hashlib.sha256()
    for part in (BATCH_SOURCE, HOST_SOURCE, FMI3_SHIM_SOURCE):
        h.update(part.read_bytes())
    for name in ("fmi2FunctionTypes.h", "fmi2TypesPlatform.h", "fmi3FunctionTypes.h"):
        if (headers / name).is_file():
            h.update((headers / name).read_bytes())
    h.update(" ".join((cc,) + FLAGS).encode())
    folder = cache_dir() / "native" / h.hexdigest()[:16]
    lib = folder / "libfltrack_batch.so"
    if lib.is_file():
        return lib
    if shutil.which(cc) is None:
        raise CHostError(f"C compiler {cc!r} not found (the native runs compile the C host)")
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{os.getpid()}.so"
    cmd = [cc, *FLAGS, f"-I{headers}", f"-I{HOST_SOURCE.parent}", str(BATCH_SOURCE),
           str(FMI3_SHIM_SOURCE), "-o", str(tmp), "-ldl", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        tmp.unlink(missing_ok=True)
        raise CHostError(f"{' '.join(cmd)}\nfailed or warned:\n{proc.stderr}")
    os.replace(tmp, lib)
    return lib


_SCRATCH = []


def scratch() -> Path:
    if not _SCRATCH:
        _SCRATCH.append(tempfile.mkdtemp(prefix="fltrack-native-"))
        atexit.register(shutil.rmtree, _SCRATCH[0], True)
    return Path(_SCRATCH[0])


class Batch:
    """One plan's FMUs loaded in a copy of the library (see the module docstring)."""

    def __init__(self, plan: Path):
        self.folder = Path(tempfile.mkdtemp(prefix="lib-", dir=scratch()))
        copy = self.folder / "libfltrack_batch.so"
        shutil.copyfile(library(), copy)
        lib = self.lib = ctypes.CDLL(str(copy))
        lib.batch_open.argtypes = [ctypes.c_char_p]
        lib.batch_message.restype = ctypes.c_char_p
        lib.batch_fetched_count.restype = ctypes.c_long
        lib.batch_fetched.argtypes = lib.batch_start_values.argtypes = [
            ctypes.POINTER(ctypes.c_double)]
        lib.batch_experiment.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                         ctypes.c_long]
        lib.batch_run.argtypes = [ctypes.c_size_t, ctypes.POINTER(ctypes.c_int), ctypes.c_char_p,
                                  ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(ctypes.c_double),
                                  ctypes.POINTER(Figures), ctypes.c_char_p,
                                  ctypes.POINTER(BatchResult)]
        code = lib.batch_open(str(plan).encode())
        if code != OK:
            raise CHostError(f"the native host could not open {plan}: {self.message()}")
        self.nfetched = lib.batch_fetched_count()
        self._experiment = None
        self.closed = False

    def message(self) -> str:
        return self.lib.batch_message().decode(errors="replace").strip()

    def experiment(self, start, stop, step, every):
        key = (start, stop, step, every)
        if key != self._experiment:
            if self.lib.batch_experiment(start, stop, step, every) != OK:
                raise CHostError(f"experiment {key}: not a fixed-step experiment the host runs")
            self._experiment = key

    def run(self, params, figures: Figures, csv_path=None):
        """One run: params [(component index, "r"|"i"|"b", value reference, value)];
        returns (status code, BatchResult)."""
        n = len(params)
        fmu = (ctypes.c_int * n)(*(p[0] for p in params))
        kinds = "".join(p[1] for p in params).encode()
        vr = (ctypes.c_uint * n)(*(p[2] for p in params))
        val = (ctypes.c_double * n)(*(float(p[3]) for p in params))
        res = BatchResult()
        code = self.lib.batch_run(n, fmu, kinds, vr, val, ctypes.byref(figures),
                                  None if csv_path is None else str(csv_path).encode(),
                                  ctypes.byref(res))
        return code, res

    def fetched(self):
        out = (ctypes.c_double * self.nfetched)()
        self.lib.batch_fetched(out)
        return list(out)

    def start_values(self):
        out = (ctypes.c_double * self.nfetched)()
        self.lib.batch_start_values(out)
        return list(out)

    def close(self):
        if not self.closed:
            self.lib.batch_close()
            self.closed = True
