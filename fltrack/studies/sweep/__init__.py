"""Sweeps: many runs of one scenario over grids and random distributions of its parameters
and experiment settings, on Dask distributed (``fltrack sweep``; docs/robustness.md, "Sweep
files").

* :mod:`.spec`: the sweep file (TOML), its validation and its runs in a deterministic order;
* :mod:`.engine`: the per-worker runner (FMUs loaded once per process, reset between runs)
  and :func:`run_sweep` (Dask LocalCluster or an existing scheduler);
* :mod:`.table`: the result table ``runs.csv`` (one whole row per run, resume) and Parquet;
* :mod:`.progress`: done, failed, rate and ETA on stderr.
"""
from .spec import SweepError, load_sweep

__all__ = ["SweepError", "load_sweep", "run_sweep"]


def run_sweep(*args, **kwargs):
    """See :func:`fltrack.studies.sweep.engine.run_sweep` (imported lazily: Dask is an extra)."""
    from .engine import run_sweep as _run
    return _run(*args, **kwargs)
