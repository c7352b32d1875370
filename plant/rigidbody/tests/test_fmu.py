"""FMU-level tests of the rigid body: bad parameters and inputs reach the host as logged
messages and FMI statuses (FMI 2 CS and FMI 3 ME + CS), and the FMU runs its core's numbers."""
import math
from contextlib import redirect_stdout
from io import StringIO

import pytest
from fmpy import simulate_fmu

from fltrack.testing import FmuRunner, refused_initialization

DISCARD = 2


@pytest.mark.parametrize("values, words", [
    ({"I[3,3]": 0.0}, ["parameter 'I'", "not positive definite"]),      # a singular inertia
    ({"M": -1.0}, ["parameter 'M'", "mass must be > 0"]),
    ({"drag_body[1]": -0.5}, ["parameter 'drag_body[1]'", ">= 0"]),
    ({"buoyancy": -2.0}, ["parameter 'buoyancy'", ">= 0"]),
])
def test_bad_parameters_are_named_and_the_fmu_refuses_to_step(fmus, values, words):
    msgs, status, terminated = refused_initialization(fmus["rigidbody_plant"], values, "bad_param")
    assert all(w in msgs for w in words), msgs
    assert status == DISCARD
    assert terminated == (0, True)


def test_nan_force_is_named_and_not_stored(fmus):
    r = FmuRunner(fmus["rigidbody_plant"], "nan_input")
    assert r.init() == [0, 0, 0]
    assert r.step(0.01) == 0
    assert r.set_many({"force_body[2]": math.nan}) == [0]
    assert any("input 'force_body[2]' = nan is not finite" in m for _, m in r.messages("error"))
    assert r.step(0.01) == DISCARD
    assert all(math.isfinite(v) for v in r.get("o_world[1]", "o_world[2]", "R[3,3]"))
    r.free()


def test_a_constant_force_accelerates_the_body_as_its_core_says(fmus):
    """F = (0.4, 0, 0) N on M = 2 kg, neutral buoyancy, no rotation: o_1 = 0.1 t^2 (RKMK4 is
    exact on this polynomial), through the FMU."""
    r = FmuRunner(fmus["rigidbody_plant"], "accelerate")
    r.init(M=2.0)
    r.set_many({"force_body[1]": 0.4})
    for _ in range(100):
        assert r.step(0.01) == 0
    (o1,) = r.get("o_world[1]")
    assert abs(o1 - 0.1) < 1e-12
    r.free()


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmi3_bad_inertia_stops_the_run_with_a_message(fmus3, fmi_type):
    log = []
    with pytest.raises(Exception):
        with redirect_stdout(StringIO()):
            simulate_fmu(str(fmus3["rigidbody_plant"]), fmi_type=fmi_type, stop_time=1.0,
                         start_values={"I[1,1]": 0.0}, debug_logging=True,
                         logger=lambda env, s, c, m: log.append((s, m.decode())))
    errors = [m for s, m in log if s == 3]
    assert errors and "parameter 'I'" in errors[0] and "not positive definite" in errors[0]
