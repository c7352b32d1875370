"""fltrack sweep through the real FMUs (issue 14): FMU reuse equals a fresh load bit for
bit; an interrupted, a worker-killed and a scheduler-killed sweep, resumed, end with the
table of an uninterrupted one; bad sweep files are named before any run.

The sweeps are small and short (case (iii), compiled set, 4 s runs) so that each test takes
seconds; the command line runs as a user runs it (a subprocess, its own Dask cluster)."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fltrack.blocks import ROOT

FLTRACK = [sys.executable, "-m", "fltrack.cli"]
DASK = str(Path(sys.executable).parent / "dask")
#: columns that say where and how long a run ran: not part of its result
WHERE = ("wall_s", "worker")

SWEEP = """description = "system test: bound against pole and mass ratio, case (iii), 4 s"
scenario = "case_iii"
set = "compiled"
[experiment]
stop = 4.0
[metrics]
window = 2.0
[[axis]]
name = "controller.pole"
range = { start = 2.0, stop = 6.0, num = 30 }
[[axis]]
name = "mass_ratio"
scale = ["plant.M", "plant.I[1,1]", "plant.I[2,2]", "plant.I[3,3]", "controller.f0"]
values = [1.0, 1.5]
"""
N_RUNS = 60


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory, compiled_fmus):
    p = tmp_path_factory.mktemp("sweep") / "grid.toml"
    p.write_text(SWEEP)
    return p


def sweep(*args, timeout=300):
    return subprocess.run(FLTRACK + ["sweep"] + [str(a) for a in args], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout)


def start(*args, **kw):
    return subprocess.Popen(FLTRACK + ["sweep"] + [str(a) for a in args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def table(out) -> dict:
    """{run: row} of runs.csv without the where/how-long columns, asserting every row is
    whole (CRLF) and no run appears twice."""
    data = (Path(out) / "runs.csv").read_bytes()
    assert data.endswith(b"\r\n"), data[-80:]
    rows = list(csv.DictReader(data.decode().splitlines()))
    runs = [int(r["run"]) for r in rows]
    assert len(runs) == len(set(runs)), "a run written twice"
    return {int(r["run"]): {k: v for k, v in r.items() if k not in WHERE} for r in rows}


def same_table(got, want):
    """Assert two tables (table()) are equal, naming the first rows that differ."""
    diff = [(k, got.get(k), want.get(k)) for k in sorted(set(got) | set(want))
            if got.get(k) != want.get(k)]
    assert not diff, f"{len(diff)} run(s) differ, first: {diff[:2]}"


def rows_in(out) -> int:
    try:
        return max(0, (Path(out) / "runs.csv").read_bytes().count(b"\n") - 1)
    except OSError:
        return 0


def wait_rows(out, n, proc, limit=120):
    t0 = time.monotonic()
    while rows_in(out) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < limit, "no rows"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def uninterrupted(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    r = sweep(sweep_file, "--out", out, "--workers", 2, "--format", "parquet")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    return out, table(out)


def test_uninterrupted_sweep_table_and_metadata(uninterrupted, sweep_file):
    out, rows = uninterrupted
    assert sorted(rows) == list(range(N_RUNS))
    first = next(csv.reader((out / "runs.csv").read_text().splitlines()))
    assert first == ["run", "key", "controller.pole", "mass_ratio", "status", "reason",
                     "max_y_last", "max_track_last", "peak_thrust", "peak_torque", "t_end",
                     "wall_s", "worker"]
    statuses = {r["status"] for r in rows.values()}
    assert statuses <= {"converged", "bounded", "diverged", "error"}
    for r in rows.values():   # every completed run has its figures; a failed one its reason
        if r["status"] in ("converged", "bounded"):
            assert r["reason"] == "" and float(r["t_end"]) == 4.0
            assert float(r["max_y_last"]) <= 100.0 and float(r["peak_thrust"]) > 0
        else:
            assert r["reason"]
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["status"] == "completed" and meta["runs"] == N_RUNS
    assert meta["text"] == sweep_file.read_text() and meta["rows"] == N_RUNS
    assert meta["versions"]["distributed"]
    import pyarrow.parquet as pq
    pt = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(pt) == N_RUNS
    for p in pt:   # the same numbers, bit for bit, as the CSV's repr
        c = rows[p["run"]]
        assert repr(p["controller.pole"]) == c["controller.pole"]
        assert (p["max_y_last"] is None and c["max_y_last"] == "") or \
            repr(p["max_y_last"]) == c["max_y_last"]


def test_same_sweep_again_redoes_nothing_and_another_is_refused(uninterrupted, sweep_file,
                                                               tmp_path):
    out, rows = uninterrupted
    before = (out / "runs.csv").read_bytes()
    r = sweep(sweep_file, "--out", out, "--workers", 1)
    assert r.returncode == 0, r.stderr
    assert f"resuming: {N_RUNS} of {N_RUNS} runs already" in r.stderr
    assert (out / "runs.csv").read_bytes() == before
    other = tmp_path / "other.toml"
    other.write_text(SWEEP.replace("num = 30", "num = 2"))
    r = sweep(other, "--out", out)
    assert r.returncode == 2 and "holds the results of another sweep" in r.stderr
    assert "--force" in r.stderr and (out / "runs.csv").read_bytes() == before


def test_resume_after_sigint_equals_uninterrupted(uninterrupted, sweep_file, tmp_path):
    """Ctrl-C (SIGINT to the whole process group, workers included) stops the sweep with
    exit 130 and the finished rows; a torn last row (a kill mid-write) is cut off; the same
    command resumes and ends with the uninterrupted table (numbers bit-identical)."""
    out = tmp_path / "out"
    p = start(sweep_file, "--out", out, "--workers", 2, start_new_session=True)
    wait_rows(out, 5, p)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted (SIGINT" in err and "Traceback" not in err
    kept = table(out)
    assert 5 <= len(kept) < N_RUNS, "the sweep ended before the signal: make it longer"
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    with open(out / "runs.csv", "ab") as fh:
        fh.write(b"59,0123456789abcdef,6.0,1.5,conv")      # a row torn mid-write
    r = sweep(sweep_file, "--out", out, "--workers", 2)
    assert r.returncode == 0, r.stderr
    assert "torn row" in r.stderr and f"resuming: {len(kept)} of {N_RUNS}" in r.stderr
    same_table(table(out), uninterrupted[1])


def test_killed_worker_loses_nothing(uninterrupted, sweep_file, tmp_path):
    """kill -9 of a worker process mid-sweep: Dask runs its run again on a new worker; every
    run is in the table once and the table is the uninterrupted one."""
    out = tmp_path / "out"
    p = start(sweep_file, "--out", out, "--workers", 2)
    wait_rows(out, 3, p)
    last = (out / "runs.csv").read_text().splitlines()[-1]
    pid = int(last.rsplit(":", 1)[1])
    os.kill(pid, signal.SIGKILL)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "Traceback" not in err
    rows = (out / "runs.csv").read_text().splitlines()[1:]
    by_killed = sum(1 for r in rows if r.endswith(f":{pid}"))
    assert by_killed < N_RUNS and len({r.rsplit(":", 1)[1] for r in rows}) >= 2
    same_table(table(out), uninterrupted[1])


def test_killed_scheduler_is_named_and_the_table_resumes(uninterrupted, sweep_file, tmp_path):
    """An external `dask scheduler` killed mid-sweep: a named error, exit 1, the rows kept;
    the same sweep resumed (here on a LocalCluster) ends with the uninterrupted table."""
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([DASK, "scheduler", "--scheduler-file", str(info), "--port", "0",
                               "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, cwd=ROOT)]
    try:
        t0 = time.monotonic()
        while not info.exists():
            assert time.monotonic() - t0 < 60, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        procs.append(subprocess.Popen([DASK, "worker", address, "--nworkers", "1", "--nthreads",
                                       "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, cwd=ROOT))
        out = tmp_path / "out"
        p = start(sweep_file, "--out", out, "--scheduler", address)
        wait_rows(out, 3, p)
        procs[0].kill()
        _, err = p.communicate(timeout=120)
        assert p.returncode == 1, err
        assert "lost the Dask scheduler" in err and "run the same command again" in err
        assert "Traceback" not in err
        kept = table(out)
        assert 3 <= len(kept) < N_RUNS
        assert json.loads((out / "sweep.json").read_text())["status"] == "error"
    finally:
        for q in procs:
            q.kill()
            q.wait()
    r = sweep(sweep_file, "--out", out, "--workers", 2)
    assert r.returncode == 0, r.stderr
    same_table(table(out), uninterrupted[1])


@pytest.mark.parametrize("fmu_set", ["python", "compiled"])
def test_reused_instances_equal_fresh_ones_bit_for_bit(fmu_set, fmus, compiled_fmus, tmp_path):
    """A worker's FMUs loaded once and reset between runs (also after a run that failed)
    give every CSV column of a fresh load, bit for bit."""
    from fltrack.studies.sweep import engine, load_sweep
    f = tmp_path / "s.toml"
    f.write_text(f'scenario = "case_iii"\nset = "{fmu_set}"\n[experiment]\nstop = 2.0\n'
                 '[[axis]]\nname = "mass_ratio"\nscale = ["plant.M"]\n'
                 'values = [1.0, -1.0, 1.5]\n[[axis]]\nname = "controller.pole"\n'
                 'values = [5.0, 3.0]\n')
    sw = load_sweep(f)
    ctx = engine.context(sw)
    runs = sw.runs
    order = [runs[0], runs[2], runs[1], runs[5], runs[0], runs[3]]   # a bad run (M < 0) inside
    engine.drop_cache()
    try:
        reused, loaded = [], set()
        for i, run in enumerate(order):
            row = engine.run_one(ctx, run, reuse=True, csv_path=tmp_path / f"reuse{i}.csv")
            reused.append(row)
            (sim,) = engine._SIMS.values()
            loaded.add(id(sim.instances["plant"].fmu))
        assert len(loaded) == 1, "the FMUs were loaded again"
    finally:
        engine.drop_cache()
    assert [r["status"] for r in reused].count("error") == 2
    assert "mass must be > 0" in reused[1]["reason"]
    for i, run in enumerate(order):
        fresh = engine.run_one(ctx, run, reuse=False, csv_path=tmp_path / f"fresh{i}.csv")
        assert (tmp_path / f"reuse{i}.csv").read_bytes() == \
            (tmp_path / f"fresh{i}.csv").read_bytes(), (fmu_set, i)
        assert {k: v for k, v in fresh.items() if k not in WHERE} == \
            {k: v for k, v in reused[i].items() if k not in WHERE}
    assert (tmp_path / "fresh0.csv").read_bytes() == (tmp_path / "fresh4.csv").read_bytes()
    assert (tmp_path / "fresh0.csv").read_bytes() != (tmp_path / "fresh3.csv").read_bytes()


BAD = [
    ('[[axis]]\nname = "plant.Mass"\nvalues = [1.0]\n',
     "scenario case_iii has no parameter plant.Mass (did you mean 'plant.M'?)"),
    ('[[axis]]\nname = "controller.Kp"\nvalues = [1.0]\n',
     "scenario case_iii has no parameter controller.Kp"),
    ('[[axis]]\nname = "plant.torque_body[1]"\nvalues = [1.0]\n',
     "plant.torque_body[1] is an input the system connects (driven by "
     "controller.torque_body[1])"),
    ('[[axis]]\nname = "p"\nset = ["controller.pole"]\nrange = { start = 1.0, stop = 2.0, '
     'num = 0 }\n', "empty range"),
    ('[sweep]\nsamples = 4\n[[axis]]\nname = "p"\nset = ["controller.pole"]\n'
     'distribution = "uniform"\nlow = 3.0\nhigh = 1.0\n', "needs low < high"),
    ('[[axis]\n', "not valid TOML"),
    # a bad value type for the variable: refused with the file, not run as "True" twice
    ('[[axis]]\nname = "plant.limits"\nvalues = [false, 2]\n',
     "axis 1 ('plant.limits'): plant.limits is Boolean: 0 or 1 (false or true) only, not 2"),
    ('[sweep]\nsamples = 2\n[[axis]]\nname = "exosystem.reference"\ndistribution = "uniform"\n'
     'low = 1.0\nhigh = 2.0\n', "a random axis draws real numbers; exosystem.reference is Integer"),
    # values the file's checks allow but the block refuses when a run assigns them (the
    # core's parameter checks: fltrack.studies.sweep.preflight), named before any run
    ('[[axis]]\nname = "exosystem.reference"\nvalues = [1, 7]\n',
     "run 1 (exosystem.reference = 7): component 'exosystem': parameter 'reference': unknown "
     "reference 7"),
    ('[[axis]]\nname = "m"\nscale = ["plant.M"]\nvalues = [1.0, -0.5]\n',
     "run 1 (m = -0.5): component 'plant': parameter 'M': mass must be > 0 kg"),
]


@pytest.mark.parametrize("body,message", BAD, ids=[m[:30] for _, m in BAD])
def test_bad_sweep_files_are_named_before_any_run(body, message, fmus, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('scenario = "case_iii"\n' + body)
    out = tmp_path / "out"
    r = sweep(f, "--out", out)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "bad.toml" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists(), "something was written"
    # refused before the cluster starts and before any progress line: the error is all
    assert r.stderr.strip().splitlines() == [r.stderr.strip()], r.stderr
    assert r.stdout == "", r.stdout
