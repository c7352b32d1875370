"""SIGINT, SIGTERM and SIGHUP: one policy, deferred to the next communication point.

A KeyboardInterrupt raised while a pythonfmu FMU's embedded interpreter runs leaves that FMU
unusable, and the cleanup that follows (fmi2Terminate, fmi2FreeInstance) then crashes the
process (docs/architecture.md).  So while a master runs, the signals only set a flag
(:func:`deferred`); the masters call :func:`check` at every communication point, between
FMU calls, and stop there with :class:`Interrupted`: the FMUs are then terminated and freed
normally, the rows so far stay in results.csv.  The command line exits 128 + the signal
number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP: a closed terminal, a dropped SSH
connection).  Where no FMU code can run any more (the summary and the plots after the FMUs
are freed: :func:`prompt`), the first signal raises Interrupted at once instead.

The **second** signal (of any of the three) means "now, but tidy": the process runs the
cleanups registered with :func:`on_second` -- the unpacked FMUs removed
(fltrack.master.system), the run's summary.json marked "interrupted" and error.txt saying
why (fltrack.studies.run), the output folder's lock released (fltrack.studies.output) --
each printing what it does, and exits with 128 + its number (os._exit: no FMU is freed, no
figure computed, no plot drawn; every row written stays, as each row is written whole).
A **third** signal during that cleanup exits at once without it (as SIGKILL would).
SIGXFSZ (a file-size limit) is ignored in the same scope, so a write beyond the limit fails
with EFBIG (a named error) instead of killing the process.
"""
import os
import signal
import stat
import sys
import threading
from contextlib import contextmanager

from .errors import MasterError

HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_pending = []     # the signals received, in order
_depth = [0]      # nesting of deferred() scopes
_prompt = [0]     # nesting of prompt() scopes: no FMU code runs, the first signal raises
_cleanups = {}    # token -> cleanup(say) run on the second signal (the newest first)


class Interrupted(MasterError):
    """A run stopped by SIGINT, SIGTERM or SIGHUP (at a communication point, or where no
    FMU code runs: :func:`prompt`)."""

    def __init__(self, signum: int, time: float | None = None, where: str = ""):
        self.signum = signum
        name = signal.Signals(signum).name
        at = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"interrupted{at} ({name}{where})", time=time)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _say(line):
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):   # no stderr any more (a closed terminal): go on silently
        pass


def _drop_dead_terminal():
    """After a SIGHUP: standard output and error that were a terminal which has hung up (a
    character device that is no terminal any more; writes to it fail with EIO) go to
    /dev/null from now on, so that the run can still stop cleanly and write its files.
    Pipes, files and a live terminal keep theirs."""
    for fd in (1, 2):
        try:
            if stat.S_ISCHR(os.fstat(fd).st_mode) and not os.isatty(fd):
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, fd)
                os.close(null)
        except OSError:
            pass


def _handler(signum, frame):
    _pending.append(signum)
    if signum == signal.SIGHUP:
        _drop_dead_terminal()
    name = signal.Signals(signum).name
    if len(_pending) == 1:
        if _prompt[0]:
            raise Interrupted(signum)
        return
    if len(_pending) == 2:
        _say(f"\n{name}, a second signal: stopping now, without the summary's figures or plots "
             "(another signal exits at once, without this cleanup)")
        for token in sorted(_cleanups, reverse=True):
            try:
                _cleanups[token](_say)
            except Exception as exc:   # the others still run
                _say(f"  cleanup failed: {type(exc).__name__}: {exc}")
        os._exit(128 + signum)
    _say(f"\n{name}, a third signal: exiting at once, without cleanup")
    os._exit(128 + signum)


_token = [0]


def on_second(cleanup):
    """Register cleanup(say) to run (the newest first) if a second signal ends the process
    (see the module docstring); returns the token for :func:`forget`.  A cleanup must be
    quick, print what it does through say(line), and may run at any point of the main
    thread's work."""
    _token[0] += 1
    _cleanups[_token[0]] = cleanup
    return _token[0]


def forget(token):
    """Unregister a cleanup of :func:`on_second`."""
    _cleanups.pop(token, None)


@contextmanager
def second_signal_cleanup(cleanup):
    """:func:`on_second` for the scope."""
    token = on_second(cleanup)
    try:
        yield
    finally:
        forget(token)


@contextmanager
def prompt(pending_too: bool = True):
    """A scope in which no FMU code runs (the FMUs are freed): a first signal raises
    :class:`Interrupted` at once (a second one is the second: the cleanup and exit), and
    with pending_too one received before the scope is raised on entry (without: a run that
    has already stopped on it).  Outside a deferred() scope (or off the main thread) it
    changes nothing."""
    if not _depth[0] or threading.current_thread() is not threading.main_thread():
        yield
        return
    _prompt[0] += 1
    try:
        if pending_too:
            check()
        yield
    finally:
        _prompt[0] -= 1


def _exit_now(signum, frame):
    """A signal after a command has stopped for one (see deferred's exit_late): exit at once
    with 128 + the signal, as the command would, not killed by it mid-exit."""
    os._exit(128 + signum)


@contextmanager
def deferred(exit_late: bool = False):
    """Within this scope (re-entrant; only the main thread can install handlers, elsewhere
    it is a no-op) SIGINT/SIGTERM/SIGHUP set a flag that :func:`check` turns into
    :class:`Interrupted`.  The previous handlers come back at the end of the outermost scope;
    a signal still pending then is left for :func:`pending`.  exit_late (the command line's
    scope, which ends just before the process exits): if a signal came within the scope, a
    later one exits at once with 128 + its number instead of the previous handler (Python's
    default would kill the exiting process: status -15 for a SIGTERM)."""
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
                signal.signal(s, _exit_now if exit_late and _pending and s in HANDLED else h)


def pending() -> int | None:
    """The first signal received in the current deferred() scope, or None."""
    return _pending[0] if _pending else None


def received() -> list[str]:
    """The names of the signals received in the current deferred() scope, in order."""
    return [signal.Signals(s).name for s in _pending]


def check(t: float | None = None, where: str = ""):
    """Raise Interrupted (naming the time t) if a signal is pending; else nothing."""
    if _pending:
        raise Interrupted(_pending[0], t, where)


def raise_if_interrupted(error):
    """Re-raise a Result's error when it is an interruption (studies running many
    simulations stop on it, rather than counting it as one failed run)."""
    if isinstance(error, Interrupted):
        raise error
