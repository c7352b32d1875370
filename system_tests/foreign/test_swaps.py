"""Each block swapped for an FMU another tool exported (exporters.py), through the system
file alone, in the paper's case (iii): `fltrack run` with both algorithms and `fltrack
verify`, against fltrack's own block.

* **CasADi plant (FMI 3.0, Model Exchange only, no units)**: the co-simulation master
  integrates it over each step with its inputs held (DOP853, rtol = atol = 1e-8).
  Against fltrack's plant as FMI 2.0 CS the difference is the plant's integration error
  of fltrack's RKMK4 at 10 ms substeps (the coupling is the same): measured 6.0e-6 m
  (Gauss-Seidel) and 2.9e-5 m (Jacobi) over 10 s; bound 1e-4 m.  Against fltrack's own
  FMI 3 plant wrapped the same way (same equations, the same solver and tolerances; only
  CasADi's states are deviations from the initial values, so rounding differs) the bound
  is 1e-9 m (measured 1.1e-13 / 1.3e-13 m).
* **pythonfmu plant (FMI 2.0 CS, no dependencies, no units)**: by the FMI rule its outputs
  depend on every input, so plant and controller form an algebraic loop the master solves
  at every communication point.  The plant's outputs are in truth states: the iteration
  converges at once and the controller sees what it sees with fltrack's plant; the same
  core does the same floating-point operations: bit-identical (bound 0 m, both algorithms).
* **pythonfmu3 controller (FMI 3.0 CS, no dependencies)**: the same core, stepped through
  fmi3DoStep: bit-identical to fltrack's controller (bound 0 m).

Runs of the pythonfmu FMUs happen in subprocesses (`python -m fltrack.cli`): their stock
binaries touch freed memory at process exit (test_foreign_fmus.py).
"""
import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from fltrack.master import CoSimulation
from fltrack.ssp import read_system
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import cli, swapped_scenario

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("fltrack_foreign_exporters_s", HERE / "exporters.py")
exporters = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = exporters
_spec.loader.exec_module(exporters)

STOP = 10.0
SWAPS = {"casadi": ("plant", exporters.build_casadi_plant_me, 1e-4),
         "pythonfmu": ("plant", exporters.build_pythonfmu_plant_cs, 0.0),
         "pythonfmu3": ("controller", exporters.build_pythonfmu3_controller_cs, 0.0)}
ALGORITHMS = ("gauss-seidel", "jacobi")


@pytest.fixture(scope="module")
def swapped(fmus, fmus3, tmp_path_factory):
    """{swap: (block, FMU path, scenario TOML)}: each foreign FMU built once."""
    out = {}
    for name, (block, builder, _) in SWAPS.items():
        folder = tmp_path_factory.mktemp(name)
        try:
            fmu = builder(folder / "fmu")
        except exporters.ExporterMissing as exc:
            if os.environ.get("FLTRACK_REQUIRE_ALL"):
                pytest.fail(str(exc))
            pytest.skip(str(exc))
        out[name] = (block, fmu, swapped_scenario(folder / "scenario", block, fmu))
    return out


@pytest.fixture(scope="module")
def references(fmus, tmp_path_factory):
    """fltrack's own case (iii) over STOP, by algorithm: Results."""
    out = {}
    for alg in ALGORITHMS:
        sc = with_options(load_scenario("case_iii"), stop=STOP, algorithm=alg)
        path = tmp_path_factory.mktemp("ref") / "r.csv"
        result = CoSimulation(sc.system, sc.parameter_sets(), sc.record).run(sc.experiment, path)
        assert result.completed, result.error
        out[alg] = Results(path)
    return out


def deviation(a, b):
    return float(np.linalg.norm(a.vector("plant.o_world") - b.vector("plant.o_world"), axis=1).max())


HEADER = {
    "casadi": ["plant: Model Exchange, integrated by the master (DOP853, rtol 1e-08, atol 1e-08)",
               "18 connection(s) plant -> controller: the source declares no unit"],
    "pythonfmu": ["plant: 26 output(s) without declared dependencies depend on every input "
                  "(FMI rule)",
                  "algebraic loop {plant, controller}: solved at every communication point "
                  "(auto, tolerance 1e-10, at most 100 iterations)"],
    "pythonfmu3": ["controller: FMI 3.0 Co-Simulation",
                   "controller: 11 output(s) without declared dependencies depend on every "
                   "input (FMI rule)"],
}
KINDS = {"casadi": {"plant": "me", "exosystem": "cs2", "controller": "cs2"},
         "pythonfmu": {"plant": "cs2", "exosystem": "cs2", "controller": "cs2"},
         "pythonfmu3": {"plant": "cs2", "exosystem": "cs2", "controller": "cs3"}}


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("swap", list(SWAPS))
def test_fltrack_run_with_the_swapped_block(swapped, references, tmp_path, swap, algorithm):
    block, fmu, toml = swapped[swap]
    out = tmp_path / "run"
    rc, text = cli("run", toml, "--stop-time", STOP, "--algorithm",
                   "gs" if algorithm == "gauss-seidel" else algorithm, "--quiet", "--no-plots",
                   "--out", out)
    assert rc == 0, text
    for line in HEADER[swap]:
        assert line in text, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["components"] == KINDS[swap]
    if swap == "pythonfmu":
        loops = summary["algebraic_loops"]
        assert loops["loops"] == [["plant", "controller"]]
        assert loops["solves"] == 2 + round(STOP / 0.01)
        # the plant has no true feedthrough: the iteration settles once the values of both
        # sides are new, at most two iterations a point (Gauss-Seidel: one, the controller
        # already saw the plant's new outputs when it stepped; Jacobi and the first exchange
        # of the initialization: two)
        assert loops["max_iterations"] <= 2
        assert loops["iterations"] <= (loops["solves"] + 2 if algorithm == "gauss-seidel"
                                       else 2 * loops["solves"])
        assert loops["jacobians"] <= 1         # auto may turn to Newton at the first one
    dev = deviation(Results(out / "results.csv"), references[algorithm])
    assert dev <= SWAPS[swap][2], (swap, algorithm, dev)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_the_casadi_plant_is_fltracks_plant_wrapped_the_same_way(swapped, tmp_path, algorithm):
    """fltrack's FMI 3 plant, stepped as Model Exchange by the same master with the same
    solver settings, against the CasADi export: only rounding differs (bound 1e-9 m)."""
    _, _, toml = swapped["casadi"]
    sc = with_options(load_scenario(toml), stop=STOP, algorithm=algorithm)
    a = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    assert a.run(sc.experiment, tmp_path / "casadi.csv").completed
    own = read_system(with_options(load_scenario("case_iii")).system)
    fmi3 = Path(own.component("plant").path).parent / "fmi3" / "plant.fmu"
    own.component("plant").path = fmi3
    b = CoSimulation(own, sc.parameter_sets(), sc.record,
                     component_options={"plant": {"interface": "me"}})
    assert b.kinds["plant"] == "me"
    assert b.run(sc.experiment, tmp_path / "own.csv").completed
    dev = deviation(Results(tmp_path / "casadi.csv"), Results(tmp_path / "own.csv"))
    assert dev <= 1e-9, dev


@pytest.mark.parametrize("swap", list(SWAPS))
def test_fltrack_verify_with_the_swapped_block(swapped, tmp_path, swap):
    """verify picks its reference by what the blocks offer: coupled model exchange where
    every block has ME (the CasADi plant has its own; the monolithic check then uses
    fltrack's plant core, the contract it implements: within verify's 1e-6 m), else the
    Richardson extrapolation of the co-simulation (the CS-only pythonfmu FMUs)."""
    block, fmu, toml = swapped[swap]
    out = tmp_path / "verify"
    rc, text = cli("verify", toml, "--stop-time", 4, "--steps", 0.0025, 0.005, 0.01, "--out", out)
    assert rc == 0, text
    assert "run 'fltrack build'" not in text
    rep = json.loads((out / "verify.json").read_text())
    if swap == "casadi":
        assert "Reference: **coupled model exchange" in text
        assert rep["monolithic_check"]["status"] == "ok", rep["monolithic_check"]
    else:
        assert "Reference: **Richardson extrapolation of the co-simulation" in text
        assert rep["monolithic_check"]["status"] == "skipped"
    fit = rep["fits"]["gauss-seidel"]
    assert 0.9 <= fit["order"] <= 1.1, fit      # first order, as for fltrack's own blocks
