"""A quick start: the command line imports only what the command it runs uses (issue 25).

``import fltrack.cli`` and ``fltrack --help`` build the whole parser without the packages a
simulation needs: not scipy (the model-exchange solvers), matplotlib (the figures), Dask
(sweeps), CasADi (building compiled FMUs), nor numpy, fmpy and lxml (loading and running
FMUs, reading SSP files).  Checked in a fresh interpreter, where nothing else has loaded them
(the run command's own imports: system_tests/test_quick_start.py)."""
import json
import subprocess
import sys

HEAVY = ("scipy", "matplotlib", "dask", "distributed", "casadi")
#: what a simulation needs and a parser does not
SIMULATION = ("numpy", "fmpy", "lxml")

PROBE = """
import contextlib, io, json, sys
import fltrack.cli
after_import = sorted({m.split(".")[0] for m in sys.modules})
if sys.argv[1] == "help":
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            fltrack.cli.main(["--help"])
    except SystemExit:
        pass
print(json.dumps([after_import, sorted({m.split(".")[0] for m in sys.modules})]))
"""


def loaded(mode):
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out)


def test_import_fltrack_cli_loads_no_heavy_package():
    after_import, _ = loaded("import")
    assert not set(after_import) & set(HEAVY + SIMULATION), after_import


def test_fltrack_help_loads_no_heavy_package():
    _, after_help = loaded("help")
    assert not set(after_help) & set(HEAVY + SIMULATION), after_help
    assert "argparse" in after_help     # the probe did build the parser
