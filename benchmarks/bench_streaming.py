"""Benchmark: peak memory of a run against its length, now that the headline figures are
computed while it steps (fltrack.studies.metrics) instead of from the CSV read back whole.

For each length N (rows), a fresh process runs ``fltrack run case_iii_compiled --no-plots``
with h = output interval = 10 ms and stop = N x 10 ms (N + 1 rows), and its peak RSS is read
from the kernel (``os.wait4``'s ru_maxrss); the figures of its summary.json are checked
against the end of the run (rows, t_end).  For the same CSVs, up to --read-max rows, a fresh
process computes the figures the way every run did before: ``summary(Results(csv))`` (the
whole file in memory), for the comparison.

Usage: python benchmarks/bench_streaming.py [--rows N ...] [--read-max N] [--keep DIR]
The CSV of the longest run is ~450 bytes a row (4.5 GB at 10^7 rows): deleted after each
length unless --keep.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
H = 0.01


def _peak(cmd, env=None):
    """(wall s, peak RSS MiB, return code) of a child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if proc.returncode:
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {proc.returncode}: {err.strip()}")
    return wall, usage.ru_maxrss / 1024.0, proc.returncode


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[10**4, 10**5, 10**6, 10**7])
    ap.add_argument("--read-max", type=int, default=10**6,
                    help="longest CSV read back whole for the comparison (rows)")
    ap.add_argument("--keep", type=Path, default=None)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_paper_run import machine
    print(f"machine: {machine()}")
    print("| rows | run wall [s] | run peak RSS [MiB] | CSV [MB] | read back whole: peak RSS [MiB] |")
    print("|---|---|---|---|---|")
    base = Path(args.keep or tempfile.mkdtemp(prefix="fltrack-bench-stream-"))
    py = sys.executable
    try:
        for n in args.rows:
            out = base / f"rows_{n}"
            wall, rss, _ = _peak([py, "-m", "fltrack.cli", "run", "case_iii_compiled",
                                  "--no-plots", "--quiet", "--force", "--out", str(out),
                                  "--step", str(H), "--output-interval", str(H),
                                  "--stop-time", repr(n * H)])
            info = json.loads((out / "summary.json").read_text())
            assert info["status"] == "completed" and info["rows"] == n + 1, info
            size = (out / "results.csv").stat().st_size / 1e6
            read = "-"
            if n <= args.read_max:
                _, r, _ = _peak([py, "-c", "import sys; from fltrack.studies.results import "
                                 "Results, summary; summary(Results(sys.argv[1]))",
                                 str(out / "results.csv")])
                read = f"{r:.1f}"
            print(f"| {n + 1} | {wall:.1f} | {rss:.1f} | {size:.0f} | {read} |", flush=True)
            if args.keep is None:
                shutil.rmtree(out, ignore_errors=True)
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
