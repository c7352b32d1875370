"""Case (iii) with fmus/compiled/plant.fmu (generated from PlantCore, docs/compiled.md)
swapped in for the Python plant FMU: only the plant's source in the system file changes.

The bound.  The compiled plant performs the Python core's IEEE-754 double operations in the
Python core's order (the CasADi trace records them; gcc -std=c99 -O2 neither contracts nor
reassociates floating-point arithmetic; sin, cos and sqrt come from the same libm as
Python's math module), and the C layer computes the substep count and size with the same
two operations as PlantCore.step.  plant/tests/test_compiled.py measures single steps and
ME evaluations bit-identical.  The only derived bound for the closed loop is therefore 0:
every recorded signal must be equal, at every communication step, over 40 s.  (On a host
whose libm differed between sin/cos and sincos, the per-step difference would be rounding
and this test would say so.)"""
import numpy as np

from fltrack.master import CoSimulation
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import swapped_scenario

STOP = 40.0
H = 0.01


def _run(scenario, csv, model_identifier):
    sc = with_options(load_scenario(scenario), step=H, output_interval=H, stop=STOP)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    # the plant really is the FMU meant (not the Python one by accident)
    assert sim.infos["plant"].model_identifier == model_identifier
    result = sim.run(sc.experiment, csv)
    assert result.completed, result.error
    return Results(csv)


def test_case_iii_with_the_compiled_plant_is_the_python_loop(fmus, compiled_plant_fmu, tmp_path):
    toml = swapped_scenario(tmp_path / "swap", "plant", compiled_plant_fmu)
    assert str(compiled_plant_fmu) in (tmp_path / "swap" / "SystemStructure.ssd").read_text()
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled")
    assert py.columns == cc.columns and len(py.time) == len(cc.time) == round(STOP / H) + 1
    assert "plant.o_world[1]" in py.columns
    worst = {n: float(np.max(np.abs(py[n] - cc[n]))) for n in py.columns}
    print(f"max |compiled - python| over {STOP} s: {max(worst.values())!r} "
          f"({len(py.columns)} signals, {len(py.time)} rows)")
    assert max(worst.values()) == 0.0, {n: d for n, d in worst.items() if d}
