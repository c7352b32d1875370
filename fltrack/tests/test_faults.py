"""The pieces of fault handling that need no FMU: the whole-row writer, the divergence
check, the results reader on a torn file, the output-folder lock, deferred signals, the
scenario type checks (system_tests/test_faults_run.py drives them through real runs)."""
import json
import os
import signal
import sys

import pytest

from fltrack.master import MasterError
from fltrack.master.interrupts import Interrupted, check, deferred, pending
from fltrack.master.rows import EPS, Diverged, Divergence, RowWriter, WriteError
from fltrack.studies.output import LOCK, locked, reserve, write_text
from fltrack.studies.results import IncompleteRowWarning, Results


def test_rows_are_the_csv_modules_bytes(tmp_path):
    import csv
    import io
    rows = [[0.0, 1.5, -2e-300], [0.1, float("inf"), 3], [0.2, float("nan"), -0.0],
            [0.3, True, False], [0.4, 5e-324, -(2 ** 70)], [0.5, 1 / 3, 1e300],
            [0.6, "a,b", 'q"'], [0.7, float("-inf"), None]]   # (the last two: not numbers)
    p = tmp_path / "r.csv"
    with RowWriter(p, ["time", "a", "b"]) as w:
        for r in rows:
            w.row(r)
    buf = io.StringIO()
    csv.writer(buf).writerows([["time", "a", "b"]] + rows)
    assert p.read_bytes() == buf.getvalue().encode()
    assert w.rows == len(rows)


def test_a_failed_write_names_the_failure_and_keeps_no_torn_row(tmp_path):
    """/dev/full: every write fails with ENOSPC; the header's failure is named, no row."""
    p = tmp_path / "r.csv"
    p.symlink_to("/dev/full")
    with pytest.raises(WriteError, match=r"cannot write .*r.csv: the disk is full \(ENOSPC\)"):
        RowWriter(p, ["time"])


def test_an_unwritable_folder_is_named(tmp_path):
    with pytest.raises(WriteError, match="cannot write"):
        RowWriter(tmp_path / "no" / "such" / "r.csv", ["time"])


def test_divergence_threshold_is_the_start_values_rounding_unit():
    d = Divergence(["a", "b"], [0.0, -50.0])
    d.check([1 / EPS, 50 / EPS], 1.0)            # at the limit: still a result
    with pytest.raises(Diverged, match=r"diverged at t = 2 s: b = -2.3e\+17 exceeds"):
        d.check([0.0, -2.3e17], 2.0)
    with pytest.raises(Diverged, match="a = nan is not finite"):
        d.check([float("nan"), 0.0], 3.0)


@pytest.mark.parametrize("bad, message", [
    ([[1.0, 2.0], [3.0], [float("nan")]], "c = nan is not finite"),
    ([[float("nan"), 1e300], [3.0], [4.0]], "a = nan is not finite"),
    ([[0.0, float("-inf")], [3.0], [4.0]], "b = -inf is not finite"),
    ([[float("inf"), float("-inf")], [0.0], [0.0]], "a = inf is not finite"),
    ([[0.0, 0.0], [-2.3e17], [0.0]], "x = -2.3e\\+17 exceeds"),   # within a's limit, not x's
    ([[0.0, 0.0], [], [9.1e15]], "c = 9.1e\\+15 exceeds"),
])
def test_the_quick_divergence_check_of_buffers_is_the_per_value_one(bad, message):
    """Divergence.check_buffers (the rows' check over the output buffers) raises what
    check() raises on the flattened values, also for a NaN that max() would skip, an
    infinity and a value within another signal's limit, and lets the values at the limits
    pass."""
    names = ["a", "b", "x", "c"]
    d = Divergence(names, [1000.0, 0.0, 1.0, 2.0])
    d.check_buffers([[1000 / EPS, -1 / EPS], [1 / EPS], [2 / EPS]], 1.0)
    d.check_buffers([[], [], []], 1.0)
    lengths = [len(b) for b in bad]
    if lengths != [2, 1, 1]:   # a buffer of another length: only the flattened order counts
        d = Divergence(["a", "b", "x"][:sum(lengths) - 1] + ["c"], [1000.0, 0.0, 1.0, 2.0][
            :sum(lengths) - 1] + [2.0])
    flat = [v for b in bad for v in b]
    with pytest.raises(Diverged, match=message):
        d.check(flat, 2.0)
    with pytest.raises(Diverged, match=message):
        d.check_buffers(bad, 2.0)


def test_a_file_ending_mid_row_is_read_without_that_row(tmp_path):
    p = tmp_path / "r.csv"
    p.write_bytes(b"time,x\r\n0.0,1.0\r\n0.1,2.0\r\n0.2,3.")      # cut mid-number
    with pytest.warns(IncompleteRowWarning, match="line 4 is an incomplete row"):
        r = Results(p)
    assert list(r.time) == [0.0, 0.1]
    p.write_bytes(b"time,x\r\n0.0,1.0\r\n0.1\r\n")                # cut after a field
    with pytest.warns(IncompleteRowWarning, match="1 fields, the header has 2"):
        assert list(Results(p).time) == [0.0]
    p.write_bytes(b"time,x\r\n0.0,1.0\r\n0.1\r\n0.2,3.0\r\n")     # bad inside: an error
    with pytest.raises(ValueError, match="line 3"):
        Results(p)


def test_the_lock_names_its_holder_and_stale_locks_are_taken_over(tmp_path):
    notes = []
    with locked(tmp_path, notes.append) as lock:
        holder = json.loads(lock.read_text())
        assert holder["pid"] == os.getpid()
        with pytest.raises(MasterError, match=f"in use by another run: pid {os.getpid()}"):
            with locked(tmp_path):
                pass
    assert not (tmp_path / LOCK).exists()
    dead = int(open("/proc/sys/kernel/pid_max").read()) + 1
    (tmp_path / LOCK).write_text(json.dumps({"pid": dead, "host": holder["host"]}))
    with locked(tmp_path, notes.append):
        pass
    assert notes == [f"  note: removed the stale lock of pid {dead} (started ?, no longer "
                     f"running) from {tmp_path}"]
    (tmp_path / LOCK).write_text(json.dumps({"pid": dead, "host": "elsewhere"}))
    with pytest.raises(MasterError, match="on host elsewhere"):   # cannot be checked
        with locked(tmp_path):
            pass


def test_reserved_room_is_used_when_the_disk_is_full(tmp_path, monkeypatch):
    p = tmp_path / "summary.json"
    reserve(p, "{}", 4096)
    assert p.stat().st_size == 4096 and json.loads(p.read_text()) == {}
    real = type(p).write_bytes

    def full(self, data):                 # a new file gets no room
        if self.name.endswith(".part"):
            raise OSError(28, "No space left on device")
        return real(self, data)

    monkeypatch.setattr(type(p), "write_bytes", full)
    assert write_text(p, '{"status": "error"}\n')
    assert p.read_text() == '{"status": "error"}\n'
    warned = []
    assert not write_text(tmp_path / "new.txt", "x", warned.append)
    assert "ENOSPC" in warned[0]


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_deferred_signal_becomes_interrupted_at_the_check():
    with deferred():
        os.kill(os.getpid(), signal.SIGTERM)   # handled at once, in this thread: a flag
        assert pending() == signal.SIGTERM
        with pytest.raises(Interrupted, match=r"interrupted at t = 1.5 s \(SIGTERM\)") as e:
            check(1.5)
        assert e.value.exit_code == 143
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_scenario_type_errors_name_the_entry(tmp_path):
    from fltrack.studies.scenario import load_scenario
    p = tmp_path / "s.toml"
    p.write_text('system = "x.ssd"\n[experiment]\nadaptive = 1\n')
    with pytest.raises(MasterError, match="'experiment.adaptive' must be true or false, not 1"):
        load_scenario(p)
