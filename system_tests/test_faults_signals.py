"""Signals beyond the first (issue 23, item 4), against a real ``fltrack run``: one policy
for SIGINT, SIGTERM and SIGHUP (fltrack.master.interrupts).  The first asks for a clean
stop at the next communication point; a second one still removes the unpacked FMUs and
the lock and marks summary.json "interrupted" (fast: no figures, no plots); a signal after
the run, while its figures or plots are made, makes the status "interrupted" -- never
"completed" beside exit status 130.  The run's TMPDIR is a test folder, so the unpacked
FMUs (fltrack-fmu-*) left behind are seen.  (On main: a second signal within 0.1 s exited
"without cleanup", rc 143, summary "running", a stale lock, 2-3 unpacked FMUs; SIGHUP was
not handled: rc 129, the same leftovers; SIGINT while plotting: rc 130, "completed".)"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from fltrack.blocks import ROOT
from fltrack.studies.output import LOCK

from .test_faults_run import FLTRACK, rows_in, summary, whole_rows


def _start(args, tmp_path):
    temp = tmp_path / "tmpdir"
    temp.mkdir()
    env = dict(os.environ, TMPDIR=str(temp))
    p = subprocess.Popen(FLTRACK + args + ["--out", str(tmp_path / "out")], cwd=ROOT,
                         text=True, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return p, tmp_path / "out", temp


def _wait(p, until, limit=60.0):
    t_end = time.monotonic() + limit
    while not until() and time.monotonic() < t_end and p.poll() is None:
        time.sleep(0.01)
    assert p.poll() is None, p.communicate()


def _left_behind(out, temp):
    """What an unclean exit leaves: the lock, unpacked FMUs in the temporary folder."""
    return ([LOCK] if (out / LOCK).exists() else []) + sorted(os.listdir(temp))


@pytest.mark.parametrize("sigs", [("SIGTERM", "SIGTERM"), ("SIGINT", "SIGHUP"), ("SIGHUP",)],
                         ids=["SIGTERM twice", "SIGINT then SIGHUP", "SIGHUP"])
def test_later_signals_still_clean_up(fmus, tmp_path, sigs):
    """The signals 5 ms apart while the python FMUs step (a 2000 s run, stopped after 20
    rows; the second comes while the first's clean stop is under way: that stop frees the
    FMUs and writes the summary and report, tens of ms, and the figures are streamed, so
    50 ms could fall after it): exit status 128 + the last signal, summary.json "interrupted" naming the
    signals, no lock, no unpacked FMU, results.csv on whole rows."""
    p, out, temp = _start(["run", "case_iii", "--stop-time", "2000", "--no-plots", "--quiet"],
                          tmp_path)
    _wait(p, lambda: rows_in(out / "results.csv") >= 20)
    for name in sigs:
        p.send_signal(getattr(signal, name))
        time.sleep(0.005)
    stdout, err = p.communicate(timeout=120)
    assert p.returncode == 128 + getattr(signal, sigs[-1]), err
    assert "Traceback" not in err, err
    info = summary(out)
    assert info["status"] == "interrupted" and not info["completed"], info
    assert all(s in info["error"] for s in sigs), info["error"]
    assert _left_behind(out, temp) == [], err
    r = whole_rows(out / "results.csv")
    assert len(r.time) >= 20
    text = (out / "error.txt").read_text()
    if len(sigs) == 2:   # the cleanup said what it did; error.txt names both signals
        assert text.startswith(f"interrupted ({sigs[0]}, then {sigs[1]})"), text
        assert "a second signal: stopping now" in err and "removing" in err and "releasing the lock" in err
    else:               # the clean stop has the figures of every row (streamed while stepping)
        assert text.startswith("interrupted at t = "), text
        assert info["rows"] == len(r.time) and "max_norm_y_last_10s" in info, info


def test_a_signal_while_plotting_is_no_completed_run(fmus, tmp_path):
    """SIGINT once the last row of a 400 s compiled run is written (8001 rows), i.e. while
    its figures and plots are made (about 4 s here): exit 130 and summary "interrupted"
    with "completed" true (results.csv is whole: 8001 rows), the plots begun removed."""
    p, out, temp = _start(["run", "case_iii_compiled", "--stop-time", "400", "--quiet"],
                          tmp_path)
    _wait(p, lambda: rows_in(out / "results.csv") >= 8001)
    p.send_signal(signal.SIGINT)
    stdout, err = p.communicate(timeout=120)
    assert p.returncode == 130, (stdout, err)
    assert "Traceback" not in err, err
    info = summary(out)
    assert info["status"] == "interrupted", info
    # (a signal within the microseconds between the last row and the master's last look
    # at the flag is the master's: "interrupted at t = 400 s", completed false)
    assert (info["completed"] is True and "after the run reached its stop time" in info["error"]
            or info["error"].startswith("interrupted at t = 400 s")), info["error"]
    assert len(whole_rows(out / "results.csv").time) == 8001
    assert not list(out.glob("*.png")) and _left_behind(out, temp) == []


def test_a_third_signal_skips_the_cleanup(tmp_path):
    """The policy itself in a small process: a cleanup that takes long (it sends the third
    signal and then sleeps 5 s) is cut short by that third signal -- the process exits at
    once (well under the 5 s) with 128 + its number, the cleanup's last line never runs."""
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from fltrack.master.interrupts import deferred, on_second
        def slow(say):
            say("cleanup started")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
            open({str(tmp_path / 'finished')!r}, "w").close()
        with deferred():
            on_second(slow)
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    """)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 128 + signal.SIGTERM, r.stderr
    assert "cleanup started" in r.stderr and "a third signal: exiting at once" in r.stderr
    assert not (tmp_path / "finished").exists() and time.monotonic() - t0 < 4.5


def test_a_closed_terminal_is_a_clean_stop(fmus, tmp_path):
    """The real SIGHUP: the run's terminal (a pty, progress line on) goes away, so the kernel
    sends SIGHUP and every later write to the terminal fails with EIO.  Exit 129, summary
    "interrupted", no lock, no unpacked FMU (on main: exit 1, summary "running": the EIO of
    the progress line ended the run before the signal was looked at)."""
    import pty
    out, temp = tmp_path / "out", tmp_path / "tmpdir"
    temp.mkdir()
    pid, fd = pty.fork()
    if pid == 0:   # the child: fltrack on the pty
        try:
            os.chdir(ROOT)
            os.environ["TMPDIR"] = str(temp)
            os.execv(sys.executable, FLTRACK + ["run", "case_iii", "--stop-time", "2000",
                                                "--no-plots", "--out", str(out)])
        finally:
            os._exit(127)
    t_end = time.monotonic() + 60
    try:
        while rows_in(out / "results.csv") < 20 and time.monotonic() < t_end:
            os.read(fd, 65536)   # the terminal shows what the run prints
    finally:
        os.close(fd)             # the terminal goes away
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 128 + signal.SIGHUP
    info = summary(out)
    assert info["status"] == "interrupted" and "SIGHUP" in info["error"], info
    assert _left_behind(out, temp) == []
    assert len(whole_rows(out / "results.csv").time) == info["rows"] >= 20
