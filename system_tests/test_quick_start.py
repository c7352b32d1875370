"""A quick start for a run (issue 25): ``fltrack run case_iii_compiled --no-plots`` loads
numpy and fmpy (it runs FMUs and sums up their rows) but not scipy (the model-exchange
solvers: a co-simulation run has none), matplotlib (no figures asked for), Dask nor CasADi.
In a fresh interpreter: nothing else has loaded them (the parser's own imports:
fltrack/tests/test_quick_start.py)."""
import json
import subprocess
import sys

HEAVY = ("scipy", "matplotlib", "dask", "distributed", "casadi")

PROBE = """
import json, sys
import fltrack.cli
rc = fltrack.cli.main(["run", "case_iii_compiled", "--no-plots", "--quiet", "--stop-time", "1.0",
                       "--out", sys.argv[1]])
print(json.dumps([rc, sorted({m.split(".")[0] for m in sys.modules})]))
"""


def test_a_compiled_co_simulation_run_loads_no_solver_figures_or_sweeps(compiled_fmus, tmp_path):
    proc = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rc, mods = json.loads(proc.stdout.strip().splitlines()[-1])
    assert rc == 0
    assert (tmp_path / "out" / "results.csv").is_file()
    assert {"numpy", "fmpy"} <= set(mods)          # the probe did run FMUs
    assert not set(mods) & set(HEAVY), sorted(set(mods) & set(HEAVY))
