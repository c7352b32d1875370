"""What fltrack tells the user on stderr while it works: a line when a long phase starts
(:func:`phase`: gcc on a generated core, the formation GIF, a container's FMUs), the progress
of a run (:class:`RunProgress`), and one rule: a progress line still open on a terminal is
ended (:func:`end_line`) before anything else is printed, so an error or a note never
starts in the middle of it.

On a terminal the progress is one line rewritten in place (``\\r``); anywhere else (a log
file, a pipe, CI) it is a line every :data:`EVERY_PERCENT` % of the run or every
:data:`EVERY_S` seconds, whichever comes first, and at the end, each ending in a newline."""
import os
import sys
import time

#: a non-terminal's progress: a line each time the run passes another EVERY_PERCENT % ...
EVERY_PERCENT = 10.0
#: ... or EVERY_S seconds of wall time went by since the last line
EVERY_S = 10.0

_OPEN = {}     # stream -> True while a terminal's progress line lacks its newline


def _write(stream, text):
    try:
        stream.write(text)
        stream.flush()
    except ValueError:              # a closed stream: the work goes on
        pass
    except OSError:                 # a terminal that hung up (EIO; SIGHUP follows): the work
        _OPEN.pop(id(stream), None)     # goes on, and its later lines go nowhere
        try:
            fd = stream.fileno()
        except (OSError, ValueError, AttributeError):
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)


def end_line(stream=None):
    """End the progress line left open on stream (default sys.stderr), if any."""
    stream = stream or sys.stderr
    if _OPEN.pop(id(stream), False):
        _write(stream, "\n")


def phase(text, stream=None):
    """One line on stderr saying what starts now (a long, otherwise silent phase)."""
    stream = stream or sys.stderr
    end_line(stream)
    _write(stream, text + "\n")


def is_tty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class RunProgress:
    """progress(t, stop, wall) of one run (the masters' callback, throttled by them to once
    a second and once at the end): see the module docstring."""

    def __init__(self, stream=None, tty: bool | None = None, every_percent=EVERY_PERCENT,
                 every_s=EVERY_S):
        self.stream = stream or sys.stderr
        self.tty = is_tty(self.stream) if tty is None else tty
        self.every_percent, self.every_s = every_percent, every_s
        self._next_pct = every_percent
        self._last = time.perf_counter()

    @staticmethod
    def text(t, stop, wall) -> str:
        return (f"  t = {t:8.3f} s of {stop:g} s ({100.0 * t / stop:5.1f} %), "
                f"{wall:6.2f} s wall")

    def __call__(self, t, stop, wall):
        line, done = self.text(t, stop, wall), t >= stop
        if self.tty:
            _write(self.stream, "\r" + line + ("\n" if done else ""))
            _OPEN[id(self.stream)] = not done
            return
        pct, now = 100.0 * t / stop, time.perf_counter()
        if done or pct >= self._next_pct or now - self._last >= self.every_s:
            _write(self.stream, line + "\n")
            self._last = now
            while self._next_pct <= pct:
                self._next_pct += self.every_percent
