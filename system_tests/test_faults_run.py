"""Faults against a real run (issue 12): signals, full / read-only disks and file-size
limits, two runs on one output folder, a closed stdout, diverging and odd experiments, bad
scenario files.  Each runs the command line as a user does (a subprocess, the real FMUs)
and asserts the message, the exit status and the rows kept: every results.csv ends on a
whole row and reads back without a warning, its row count is the summary's.

Where the filesystem faults come from (the machine: root in a container): a full disk is a
small tmpfs (mount works as root here; elsewhere results.csv is a symlink to /dev/full, so
the header's write fails), a read-only folder a tmpfs mounted read-only (chmod 555 does not
stop root; without mount the test is skipped), a file-size limit RLIMIT_FSIZE set in the
child (the run ignores SIGXFSZ, so the write fails with EFBIG).
"""
import json
import os
import random
import resource
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from fltrack.blocks import ROOT
from fltrack.studies.output import LOCK
from fltrack.studies.results import Results

FLTRACK = [sys.executable, "-m", "fltrack.cli"]


def fltrack(*args, **kw):
    return subprocess.run(FLTRACK + [str(a) for a in args], capture_output=True, text=True,
                          cwd=ROOT, timeout=kw.pop("timeout", 300), **kw)


def whole_rows(csv_path):
    """The rows of a results file, asserting it ends on a whole row (CRLF) and reads back
    without an IncompleteRowWarning."""
    data = Path(csv_path).read_bytes()
    assert data.endswith(b"\r\n"), data[-80:]
    assert b"\0" not in data
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return Results(csv_path)


def summary(out):
    return json.loads((Path(out) / "summary.json").read_text())


def rows_in(csv_path):
    try:
        return Path(csv_path).read_bytes().count(b"\n") - 1
    except FileNotFoundError:
        return 0


# --- signals ------------------------------------------------------------------------

RUNS = {"run": ["run", "case_iii", "--stop-time", "2000", "--no-plots", "--quiet"],
        "run --model-exchange": ["run", "case_iii", "--model-exchange", "--stop-time", "2000",
                                 "--no-plots", "--quiet"],
        "verify": ["verify", "case_iii", "--stop-time", "2000"],
        "convergence": ["convergence", "case_iii", "--no-bisect"]}


def _interrupt(args, out, sig, started):
    """Start fltrack, wait until started(out) (or 60 s), then 0.2-1.2 s more (seeded: a
    different point of the run each time), send sig; (returncode, stdout, stderr)."""
    p = subprocess.Popen(FLTRACK + args + ["--out", str(out)], cwd=ROOT, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t_end = time.monotonic() + 60
    while not started(out) and time.monotonic() < t_end and p.poll() is None:
        time.sleep(0.05)
    time.sleep(random.Random(f"{args}{sig}").uniform(0.2, 1.2))
    assert p.poll() is None, p.communicate()
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=120)
    return p.returncode, stdout, stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("what", ["run", "run --model-exchange"])
def test_a_signal_stops_a_run_at_a_communication_point(fmus, fmus3, tmp_path, what, sig):
    """SIGINT / SIGTERM in a 2000 s run: 'interrupted at t = ...' naming the signal, exit
    128 + signal, error.txt and summary.json (status interrupted) written, results.csv
    complete to its last whole row, every row the summary counts.  (On main before issue 12:
    SIGINT segfaulted in fmi2Terminate, SIGTERM lost the buffered rows.)"""
    out = tmp_path / "out"
    rc, _, err = _interrupt(RUNS[what], out, sig, lambda o: rows_in(o / "results.csv") >= 20)
    name = signal.Signals(sig).name
    assert rc == 128 + sig, err
    assert "Traceback" not in err and "interrupted at t = " in err and name in err, err
    text = (out / "error.txt").read_text()
    assert text.startswith("interrupted at t = ") and name in text
    info = summary(out)
    assert info["status"] == "interrupted" and not info["completed"]
    r = whole_rows(out / "results.csv")
    assert len(r.time) == info["rows"] >= 20
    t_int = float(text.split("t = ")[1].split(" s")[0])   # printed with %.6g
    assert r.time[-1] <= t_int * (1 + 1e-6) and t_int < 2000.0


@pytest.mark.parametrize("what, sig", [("verify", signal.SIGTERM),
                                       ("convergence", signal.SIGINT)])
def test_a_signal_stops_a_study(fmus, fmus3, tmp_path, what, sig):
    """verify and convergence run many simulations: the signal stops the study (not just
    the simulation in progress, which a study would count as one failed run), error.txt in
    its folder, exit 128 + signal."""
    out = tmp_path / "out"
    rc, stdout, err = _interrupt(RUNS[what], out, sig, lambda o: (o / LOCK).exists())
    assert rc == 128 + sig, (stdout[-500:], err)
    assert "Traceback" not in err and "interrupted" in err, err
    assert (out / "error.txt").read_text().startswith("interrupted")
    assert not (out / LOCK).exists()


# --- the output folder's filesystem -------------------------------------------------------

def _mount_tmpfs(path, options):
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                       capture_output=True)
    return r.returncode == 0


@pytest.fixture
def tmpfs(tmp_path):
    """mount(options) -> a fresh tmpfs folder, or None where mounting is not allowed."""
    mounted = []

    def mount(options):
        p = tmp_path / f"mnt{len(mounted)}"
        if not _mount_tmpfs(p, options):
            return None
        mounted.append(p)
        return p

    yield mount
    for p in mounted:
        subprocess.run(["umount", str(p)], capture_output=True)


def test_a_full_disk_keeps_the_whole_rows_and_says_so(fmus, tmpfs, tmp_path):
    """The disk fills mid-run (a 192 kB tmpfs; results.csv of case (iii) at 10 ms rows is
    ~1.8 MB): 'the disk is full (ENOSPC)' naming results.csv and the time, exit 1; the rows
    before stay whole; summary.json and error.txt are still written, into the room the run
    reserved for them at its start (fltrack.studies.output.reserve).  --max-values inf: the
    bound that refuses a run whose CSV cannot fit the free disk (master/output_size.py)
    replaced, so that the disk fills mid-run."""
    disk = tmpfs("size=192k")
    if disk is None:   # no mount: every write of results.csv fails (/dev/full)
        out = tmp_path / "out"
        out.mkdir()
        (out / "results.csv").symlink_to("/dev/full")
    else:
        out = disk / "out"
    r = fltrack("run", "case_iii", "--output-interval", "0.01", "--out", out, "--no-plots",
                "--quiet", "--max-values", "inf")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "results.csv" in r.stderr and "the disk is full (ENOSPC)" in r.stderr
    assert "the disk is full (ENOSPC)" in (out / "error.txt").read_text()
    info = summary(out)
    assert info["status"] == "error" and "ENOSPC" in info["error"]
    if disk is not None:
        res = whole_rows(out / "results.csv")
        assert len(res.time) == info["rows"] > 50
        assert f"the {info['rows']} whole row(s) written before are kept" in r.stderr


def test_a_read_only_folder_is_a_named_error(fmus, tmpfs):
    """A read-only file system (a tmpfs mounted ro): refused before anything runs, the
    folder named, exit 1.  (chmod 555 does not stop root, which these tests run as; without
    mount the test is skipped.)"""
    ro = tmpfs("size=64k,ro")
    if ro is None:
        pytest.skip("mount not allowed: no read-only file system to test with")
    r = fltrack("run", "case_i", "--stop-time", "1", "--out", ro / "out", "--no-plots",
                "--quiet")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert f"cannot write {ro / 'out'}: read-only file system (EROFS)" in r.stderr


def test_a_file_size_limit_is_a_named_error(fmus, tmp_path):
    """RLIMIT_FSIZE of 1 MB in the child (above the FMUs' largest file, 0.44 MB, below the
    run's 1.8 MB of results): 'a file-size limit (ulimit -f) was reached (EFBIG)' at a
    named time, exit 1, the rows before whole (without the run ignoring SIGXFSZ the kernel
    would kill it)."""
    limit = 1_000_000

    def pre():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "out"
    r = fltrack("run", "case_iii", "--output-interval", "0.01", "--out", out, "--no-plots",
                "--quiet", preexec_fn=pre)
    assert r.returncode == 1, r.stderr
    assert "file-size limit (ulimit -f) was reached (EFBIG)" in r.stderr
    res = whole_rows(out / "results.csv")
    assert 0 < len(res.time) == summary(out)["rows"]
    assert (out / "results.csv").stat().st_size <= limit
    assert "EFBIG" in (out / "error.txt").read_text()


# --- two runs, one folder -------------------------------------------------------------------

def test_a_second_run_on_a_folder_in_use_is_refused(fmus, tmp_path):
    """While a run holds its folder, a second one is refused naming the holder (pid, host,
    start time, command), exit 2, and the first finishes untouched; a lock left by a dead
    process (same host, pid gone) is taken over with a note."""
    out = tmp_path / "out"
    first = subprocess.Popen(FLTRACK + ["run", "case_iii", "--stop-time", "2000", "--out",
                                        str(out), "--no-plots", "--quiet"], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 60
        while rows_in(out / "results.csv") < 5 and time.monotonic() < t_end:
            time.sleep(0.05)
        second = fltrack("run", "case_i", "--stop-time", "1", "--out", out, "--no-plots",
                         "--quiet")
        assert second.returncode == 2
        assert f"is in use by another run: pid {first.pid} on host {os.uname().nodename}" \
            in second.stderr, second.stderr
        assert "--stop-time 2000" in second.stderr
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
        assert first.returncode == 130
        assert summary(out)["scenario"] == "case_iii"
        whole_rows(out / "results.csv")
    finally:
        if first.poll() is None:
            first.kill()
    dead = int(Path("/proc/sys/kernel/pid_max").read_text()) + 1   # no process has it
    (out / LOCK).write_text(json.dumps({"pid": dead, "host": os.uname().nodename,
                                        "started": "then", "command": "fltrack run"}))
    # the earlier run's outputs are there: --force replaces them (fltrack.cli._fresh_folder)
    r = fltrack("run", "case_i", "--stop-time", "1", "--out", out, "--no-plots", "--quiet",
                "--force")
    assert r.returncode == 0, r.stderr
    assert f"removed the stale lock of pid {dead}" in r.stdout
    assert not (out / LOCK).exists()


# --- the terminal ---------------------------------------------------------------------------

def test_a_closed_stdout_is_no_traceback(fmus, tmp_path):
    """``fltrack run ... | head -1``: the pipe closes after the first line; the run goes on
    to write its files, no BrokenPipeError traceback."""
    p = subprocess.Popen(FLTRACK + ["run", "case_i", "--stop-time", "2", "--out",
                                    str(tmp_path), "--no-plots"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = p.stdout.readline()
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert first.startswith(b"case_i:")
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode == 0
    assert summary(tmp_path)["status"] == "completed"


# --- no silent nonsense ---------------------------------------------------------------------

def test_a_diverged_run_is_not_a_success(fmus, tmp_path):
    """case (i) at h = 1 s: the thrust reaches 1.2e84 N in one step.  Reported as diverged
    (summary status, error.txt, exit 1) naming the signal and time; the threshold is
    max(1, |start value|) / eps (fltrack.master.rows.Divergence)."""
    r = fltrack("run", "case_i", "--step", "1", "--stop-time", "1", "--out", tmp_path,
                "--no-plots", "--quiet")
    assert r.returncode == 1
    assert "the run diverged at t = 1 s: controller.thrust = 1.19682e+84" in r.stderr
    info = summary(tmp_path)
    assert info["status"] == "diverged" and not info["completed"]
    assert "diverged" in (tmp_path / "error.txt").read_text()


def test_a_stable_run_is_not_called_diverged(fmus, tmp_path):
    """The threshold's other side: case (iii) over 40 s at 10 ms (peak thrust 164 N, torque
    1211 N m) completes."""
    r = fltrack("run", "case_iii", "--out", tmp_path, "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    assert summary(tmp_path)["status"] == "completed"
    assert not (tmp_path / "error.txt").exists()


@pytest.mark.parametrize("extra, stop, rows", [
    ((), "1.03", 22),                                          # 0.05 s rows, then 1.03
    (("--model-exchange",), "0.33", 8),                         # the ME master too
    (("--step", "1e-7"), "1e-4", 2)])                           # rows 0.05 s apart > run
def test_the_stop_time_always_gets_its_row(fmus, fmus3, tmp_path, extra, stop, rows):
    """A stop time that is not a multiple of the output interval (0.05 s in case (i)) gets
    its own last row (on main: dropped; the 1e-7 s step wrote the first row only)."""
    r = fltrack("run", "case_i", "--stop-time", stop, *extra, "--out", tmp_path, "--no-plots",
                "--quiet")
    assert r.returncode == 0, r.stderr
    res = whole_rows(tmp_path / "results.csv")
    assert len(res.time) == rows
    assert res.time[-1] == pytest.approx(float(stop), rel=1e-12)


def test_a_system_without_an_exosystem_shows_the_real_error(fmus, tmp_path):
    """The quadrotor system with its exosystem removed: no KeyError from the summary (on
    main: 'KeyError ... target_pos' hid the run's error); the run's own error (the loop,
    fed no reference, diverges) is printed, the summary has the figures it can have."""
    src = (ROOT / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    a = src.index('<ssd:Component name="exosystem"')
    b = src.index("</ssd:Component>", a) + len("</ssd:Component>")
    ssd = "\n".join(line for line in (src[:a] + src[b:]).splitlines()
                    if 'Element="exosystem"' not in line)
    ssd = ssd.replace('source="../../fmus/', f'source="{ROOT / "fmus"}/')
    (tmp_path / "SystemStructure.ssd").write_text(ssd)
    # the controller's reference inputs bound at their start values 0 (what they held when
    # unconnected): an undriven core input is refused since issue 23 (master/undriven.py)
    bound = "".join(f'"controller.target_{q}[{i}]" = 0.0\n'
                    for q in ("pos", "vel", "acc", "jerk", "snap") for i in (1, 2, 3))
    (tmp_path / "s.toml").write_text('system = "SystemStructure.ssd"\n'
                                     "[experiment]\nstop = 1.0\nstep = 0.01\n"
                                     "[parameters]\n" + bound)
    r = fltrack("run", tmp_path / "s.toml", "--out", tmp_path / "out", "--no-plots", "--quiet")
    assert "Traceback" not in r.stderr and "KeyError" not in r.stderr
    assert r.returncode == 1 and "error: the run diverged" in r.stderr
    info = summary(tmp_path / "out")
    assert "peak_thrust" in info and "max_norm_y" not in info


SSD = ROOT / "scenarios" / "quadrotor" / "SystemStructure.ssd"


@pytest.mark.parametrize("text, message", [
    (f'system = "{SSD}"\n[experiment]\nstop = "10"\n',
     "'experiment.stop' must be a number (no quotes), not '10'"),
    ("system = 5\n", "'system' must be a string (the system file's path), not 5"),
    (f'system = "{SSD}"\nparameter_sets = "a.ssv"\n',
     "'parameter_sets' must be a list of strings")])
def test_scenario_type_errors_are_named(tmp_path, text, message):
    """On main: a traceback (TypeError deep in the experiment check, or in Path)."""
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    r = fltrack("run", toml, "--out", tmp_path / "out", "--no-plots", "--quiet")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"scenario {toml.name}: {message}" in r.stderr, r.stderr
