"""What fltrack prints while it works (fltrack.studies.console; issue 24, silent phases): a
run's progress off a terminal is whole lines (no carriage returns), on a terminal its line is
ended before an error is printed, and the long phases (gcc on a generated core, the
formation GIF, a container's FMUs) say when they start.  The commands run as a user runs them
(a subprocess; a pseudo-terminal where the terminal matters)."""
import os
import pty
import re
import signal
import subprocess
import sys
import time

from fltrack.blocks import ROOT

FLTRACK = [sys.executable, "-m", "fltrack.cli"]
#: a Python-FMU run of ~5 s wall (case (iii), 20 s at h = 1 ms: 5.5 s measured on the loaded
#: 2-core VM), long enough for the masters' progress callback (at most once a second) to
#: report several times before the end
LONG_RUN = ["run", "case_iii", "--step", "0.001", "--stop-time", "20", "--no-plots", "--force"]
PROGRESS = re.compile(r"  t = +[\d.]+ s of 20 s \( *[\d.]+ %\), +[\d.]+ s wall")


def test_progress_off_a_terminal_is_one_line_per_report(fmus, tmp_path):
    """stderr to a pipe (a log file, CI): each report a line of its own ending in a newline;
    before, every report was a carriage return on one endless line."""
    r = subprocess.run(FLTRACK + LONG_RUN + ["--out", tmp_path], capture_output=True,
                       cwd=ROOT, timeout=300)       # bytes: text mode would turn \r into \n
    err = r.stderr.decode()
    assert r.returncode == 0, err
    assert "\r" not in err, repr(err[:300])
    lines = [ln for ln in err.split("\n") if "s wall" in ln]
    assert len(lines) >= 2, err        # ~5 s wall: a report every second or 10 %
    assert all(PROGRESS.fullmatch(ln) for ln in lines), lines
    assert lines[-1].startswith("  t =   20.000 s of 20 s (100.0 %)"), lines


def _on_a_terminal(args, interrupt_after):
    """Run fltrack with stdout and stderr on a pseudo-terminal; SIGINT once `interrupt_after`
    has been printed.  Returns (exit status, everything printed)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(FLTRACK + args, stdin=subprocess.DEVNULL, stdout=slave,
                            stderr=slave, cwd=ROOT, start_new_session=True)
    os.close(slave)
    out, sent, t0 = b"", False, time.monotonic()
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:        # EIO: the child closed the terminal (it exited)
            break
        if not chunk:
            break
        out += chunk
        if not sent and interrupt_after in out:
            proc.send_signal(signal.SIGINT)
            sent = True
        assert time.monotonic() - t0 < 300, out[-300:]
    os.close(master)
    return proc.wait(timeout=60), out.decode()


def test_progress_line_is_ended_before_the_error(fmus, tmp_path):
    """On a terminal the progress is one line rewritten in place; a run stopped mid-way
    (here: interrupted after its first report) prints its error on a line of its own.
    Before, the error began right after the progress line's last character."""
    rc, text = _on_a_terminal(LONG_RUN + ["--out", str(tmp_path)], b"s wall")
    assert rc == 130, text
    assert "\r  t =" in text, text                   # in place, on a terminal
    at = text.index("error: ")
    assert text[at - 2:at] == "\r\n", repr(text[at - 80:at + 40])   # the pty's newline
    assert not re.search(r"wall[^\r\n]", text), repr(text)          # nothing glued to it


def test_long_phases_say_when_they_start(fmus, tmp_path, capfd):
    """gcc on a block's generated C (minutes for the exosystem: said so above 1 MB), once
    per process for both standards; the formation GIF (0.45 s a frame); a container's FMUs:
    each a line on stderr when it starts.  Before, all three were silent."""
    from fltrack.build.compiled import build_compiled, build_compiled3, clear_caches
    from fltrack.build.platforms import HOST
    from fltrack.studies.scenario import load_scenario
    from fltrack.toolchains.container import build_container
    clear_caches()          # compile again (the 31 kB unicycle plant: seconds)
    build_compiled("unicycle_plant", tmp_path / "c2", platforms=[HOST])
    build_compiled3("unicycle_plant", tmp_path / "c3", platforms=[HOST])
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("compiling the generated C of ")]
    assert len(lines) == 1, err                  # the FMI 3 build reuses the object
    assert re.fullmatch(rf"compiling the generated C of unicycle_plant for {HOST} \(0\.0\d+ MB, "
                        r"gcc -O2\) \.\.\.", lines[0]), lines
    sc = load_scenario("case_iii")
    build_container(sc.system, sc.parameter_sets(), 0.01, tmp_path / "loop.fmu",
                    record=sc.record, start=0.0, stop=1.0)
    assert re.search(r"^container: unpacking the 3 FMUs of quadrotor \([\d.]+ MB zipped\) and "
                     r"packing them with fmpy's container binary into .*loop\.fmu \.\.\.$",
                     capfd.readouterr().err, re.M)
    r = subprocess.run(FLTRACK + ["run", "formation_nominal", "--stop-time", "1",
                                  "--quiet", "--out", tmp_path / "f"], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    # 1 s at a frame every 0.25 s: frames at 0, 0.25, 0.5, 0.75, 1
    assert "  writing formation.gif: 5 frames, ~0.45 s each" in r.stderr, r.stderr
    assert (tmp_path / "f" / "formation.gif").is_file()
