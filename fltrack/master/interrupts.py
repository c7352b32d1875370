"""SIGINT and SIGTERM, deferred to the next communication point.

A KeyboardInterrupt raised while a pythonfmu FMU's embedded interpreter runs leaves that FMU
unusable, and the cleanup that follows (fmi2Terminate, fmi2FreeInstance) then crashes the
process (docs/architecture.md).  So while a master runs, the two signals only set a flag
(:func:`deferred`); the masters call :func:`check` at every communication point, between
FMU calls, and stop there with :class:`Interrupted`: the FMUs are then terminated and freed
normally, the rows so far stay in results.csv.  The command line exits 128 + the signal
number (130 for SIGINT, 143 for SIGTERM).

A second signal of either kind while the first is pending means "now": the process exits
at once with 128 + its number (os._exit: no cleanup; the rows written so far stay, as each
row is written whole).  SIGXFSZ (a file-size limit) is ignored in the same scope, so a write
beyond the limit fails with EFBIG (a named error) instead of killing the process.
"""
import os
import signal
import sys
import threading
from contextlib import contextmanager

from .errors import MasterError

HANDLED = (signal.SIGINT, signal.SIGTERM)
_pending = []     # the signals received, in order
_depth = [0]      # nesting of deferred() scopes


class Interrupted(MasterError):
    """A run stopped by SIGINT or SIGTERM at a communication point."""

    def __init__(self, signum: int, time: float | None = None, where: str = ""):
        self.signum = signum
        name = signal.Signals(signum).name
        at = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"interrupted{at} ({name}{where})", time=time)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _handler(signum, frame):
    if _pending:
        sys.stderr.write(f"\n{signal.Signals(signum).name} again: exiting at once, without "
                         "cleanup\n")
        sys.stderr.flush()
        os._exit(128 + signum)
    _pending.append(signum)


@contextmanager
def deferred():
    """Within this scope (re-entrant; only the main thread can install handlers, elsewhere
    it is a no-op) SIGINT/SIGTERM set a flag that :func:`check` turns into
    :class:`Interrupted`.  The previous handlers come back at the end of the outermost scope;
    a signal still pending then is left for :func:`pending`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _depth[0] += 1
    old = None
    if _depth[0] == 1:
        _pending.clear()
        old = {s: signal.signal(s, _handler) for s in HANDLED}
        if hasattr(signal, "SIGXFSZ"):
            old[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    finally:
        _depth[0] -= 1
        if old is not None:
            for s, h in old.items():
                signal.signal(s, h)


def pending() -> int | None:
    """The first signal received in the current deferred() scope, or None."""
    return _pending[0] if _pending else None


def check(t: float | None = None, where: str = ""):
    """Raise Interrupted (naming the time t) if a signal is pending; else nothing."""
    if _pending:
        raise Interrupted(_pending[0], t, where)


def raise_if_interrupted(error):
    """Re-raise a Result's error when it is an interruption (studies running many
    simulations stop on it, rather than counting it as one failed run)."""
    if isinstance(error, Interrupted):
        raise error
