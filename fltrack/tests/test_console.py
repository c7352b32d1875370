"""What is printed on stderr while fltrack works (fltrack.studies.console, the sweep's
progress): the rules, without a run (system_tests/test_console_output.py runs the commands)."""
import io

from fltrack.studies import console
from fltrack.studies.sweep.progress import SweepProgress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_off_a_terminal_a_line_every_ten_percent_or_ten_seconds(monkeypatch):
    """Reports at 1 s cadence (the masters' throttle): a line when the run passes the next
    10 % or when 10 s went by, and at the end; every line whole."""
    clock = Clock()
    monkeypatch.setattr(console.time, "perf_counter", clock)
    out = io.StringIO()
    p = console.RunProgress(out, tty=False)
    # a slow run: 0.5 % a second -> a line each 10 s (at 5 %, 10 %, 15 %: the time rule)
    for k in range(1, 31):
        clock.t = float(k)
        p(k * 0.2, 40.0, float(k))
    lines = out.getvalue().split("\n")
    assert [ln.split("(")[1].split(")")[0] for ln in lines[:-1]] == ["  5.0 %", " 10.0 %", " 15.0 %"]
    assert lines[-1] == "" and "\r" not in out.getvalue()
    # a fast one: 25 % a report -> each report passes a 10 % mark
    out2 = io.StringIO()
    q = console.RunProgress(out2, tty=False)
    for k in (1, 2, 3, 4):
        clock.t += 0.1
        q(k * 10.0, 40.0, 0.1 * k)
    lines = out2.getvalue().splitlines()
    assert len(lines) == 4 and lines[-1].startswith("  t =   40.000 s of 40 s (100.0 %)"), lines


def test_an_open_terminal_line_is_ended_before_other_output():
    out = io.StringIO()
    p = console.RunProgress(out, tty=True)
    p(1.0, 4.0, 1.0)
    assert out.getvalue().startswith("\r  t =") and not out.getvalue().endswith("\n")
    console.phase("error: something", out)
    assert out.getvalue().endswith(" s wall\nerror: something\n"), repr(out.getvalue())
    console.end_line(out)                      # nothing open: nothing written
    assert out.getvalue().endswith("something\n")
    p(4.0, 4.0, 2.0)                           # the end closes its own line
    console.end_line(out)
    assert out.getvalue().endswith("s wall\n") and not out.getvalue().endswith("\n\n")


def test_sweep_progress_off_a_terminal_does_not_repeat_its_last_line():
    out = io.StringIO()
    p = SweepProgress(2, stream=out, tty=False, every=0.0)
    p.update(False)
    p.update(True)
    p.finish()            # the counts of the last line: not written again
    lines = out.getvalue().splitlines()
    assert [ln.split(",")[:2] for ln in lines] == [["sweep: 1/2 runs done", " 0 failed"],
                                                   ["sweep: 2/2 runs done", " 1 failed"]]
