"""Progress of a sweep on stderr: runs done (of the total), failed (status error or
diverged), the rate over this session's runs and the ETA of the rest.  On a terminal one
status line rewritten in place; otherwise (a log file, CI) a line every `every` seconds and
at the end."""
import sys
import time


class SweepProgress:
    def __init__(self, total: int, done: int = 0, failed: int = 0, stream=None,
                 every: float = 10.0, tty: bool | None = None):
        self.total = total
        self.done = done          # rows in the table (earlier sessions' included)
        self.failed = failed
        self.new = 0              # runs finished in this session (the rate's)
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.every = every
        self.t0 = time.perf_counter()
        self._last = -1e300
        self._said = None          # (done, failed) of the last line written

    def line(self) -> str:
        wall = time.perf_counter() - self.t0
        rate = self.new / wall if wall > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        return (f"sweep: {self.done}/{self.total} runs done, {self.failed} failed, "
                f"{rate:.2f} runs/s, ETA {eta}")

    def update(self, failed: bool):
        self.done += 1
        self.new += 1
        self.failed += bool(failed)
        now = time.perf_counter()
        if self.tty:
            self._write("\r" + self.line() + "\033[K")
        elif now - self._last >= self.every:
            self._last = now
            self._write(self.line() + "\n")

    def finish(self):
        if self.tty:
            self._write("\r" + self.line() + "\033[K\n")
        elif self._said != (self.done, self.failed):   # not the same counts twice
            self._write(self.line() + "\n")

    def _write(self, text):
        self._said = (self.done, self.failed)
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):   # a closed stderr: the sweep goes on
            pass
