"""FMU-level tests of the planar vehicle: fmpy runs both FMUs (FMI 2.0 CS, FMI 3.0 ME and CS)
against the core, and bad parameters and inputs reach the host as logged messages naming
them with an FMI error status."""
import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from fltrack.pvtol_plant.core import PvtolPlantCore
from fltrack.pvtol_plant.interface import INTERFACE
from fltrack.testing import Fmu3Runner, FmuRunner, refused_initialization

DISCARD = 2
PARAMS = {"M": 2.0, "J": 0.5, "g": 1.0, "theta0": 2.0, "drag_body[1]": 0.3,
          "drag_body[2]": 0.1, "v0_world[1]": 1.0}
INPUTS = {"thrust": 3.0, "torque": 0.1, "dist_accel_world[1]": 0.2, "dist_angaccel": -0.05}


def core_run(h, n):
    core = PvtolPlantCore({**{p: INTERFACE.var(p).start for p in INTERFACE.parameters}, **PARAMS})
    u = [INPUTS[k] for k in ("thrust", "torque", "dist_accel_world[1]")] + [0.0, INPUTS["dist_angaccel"]]
    x, out = core.initial_state(), []
    for k in range(n):
        x = core.step(k * h, h, x, u)
        out.append(core.outputs((k + 1) * h, x, u))
    return np.array(out)


@pytest.mark.parametrize("fmi", ["fmi2", "fmi3"])
def test_cosimulation_through_fmpy_is_the_core(fmus, fmus3, fmi):
    """fmpy's Co-Simulation driver (constant inputs as start values) gives the core's step
    results at every communication point, to rounding (fmpy's step sizes are differences of
    its time grid, not exactly 0.01 s: measured 1.3e-15)."""
    fmu = fmus["pvtol_plant"] if fmi == "fmi2" else fmus3["pvtol_plant"]
    res = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=2.0, step_size=0.01,
                       output_interval=0.01, start_values={**PARAMS, **INPUTS},
                       output=INTERFACE.outputs)
    ref = core_run(0.01, 200)
    got = np.stack([res[n] for n in INTERFACE.outputs], axis=1)[1:]
    assert np.abs(got - ref).max() <= 1e-12 * (1.0 + np.abs(ref).max())


def test_model_exchange_through_fmpy_agrees_with_the_core(fmus3):
    """FMI 3.0 Model Exchange under fmpy's CVode (rtol 1e-10) against the core's RK4 at
    1 ms: the same trajectory to 1e-6 relative."""
    res = simulate_fmu(str(fmus3["pvtol_plant"]), fmi_type="ModelExchange", stop_time=2.0,
                       output_interval=0.01, relative_tolerance=1e-10,
                       start_values={**PARAMS, **INPUTS}, output=INTERFACE.outputs)
    ref = core_run(0.001, 2000)[9::10]
    got = np.stack([res[n] for n in INTERFACE.outputs], axis=1)[1:]
    assert np.abs(got - ref).max() <= 1e-6 * (1.0 + np.abs(ref).max())


@pytest.mark.parametrize("values, words", [
    ({"M": -1.0}, ["parameter 'M'", "mass must be > 0"]),
    ({"J": 0.0}, ["parameter 'J'", "moment of inertia must be > 0"]),
    ({"drag_body[1]": -0.5}, ["parameter 'drag_body[1]'", "must be >= 0"]),
    ({"max_substep": -1.0}, ["parameter 'max_substep'", "must be > 0"]),
])
def test_bad_parameters_are_named_fmi2(fmus, values, words):
    msgs, status, terminated = refused_initialization(fmus["pvtol_plant"], values, "bad_param")
    assert all(w in msgs for w in words), msgs
    assert status == DISCARD
    assert terminated == (0, True)


@pytest.mark.parametrize("me", [False, True])
def test_bad_parameter_is_named_fmi3(fmus3, me):
    r = Fmu3Runner(fmus3["pvtol_plant"], "bad_param3", me=me)
    r.init({"drag_body[2]": -1.0})
    assert any("parameter 'drag_body[2]'" in m and "must be >= 0" in m for m in r.errors()), r.errors()
    if not me:
        assert r.step(0.01)[0] != 0


def test_nan_input_is_named_and_not_stored(fmus):
    r = FmuRunner(fmus["pvtol_plant"], "nan_input")
    r.init()
    assert r.step(0.01) == 0
    r.set_many({"torque": math.nan})
    assert any("input 'torque' = nan is not finite" in m for _, m in r.messages("error"))
    assert r.step(0.01) == DISCARD
    assert all(math.isfinite(v) for v in r.get("o_world[1]", "theta", "R[2,2]"))
    r.free()
