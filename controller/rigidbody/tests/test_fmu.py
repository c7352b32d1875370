"""FMU-level tests of the rigid-body controller: bad gains and attitudes are named (FMI 2 CS,
FMI 3 ME + CS), the force and torque feed through from the measurements."""
from contextlib import redirect_stdout
from io import StringIO

import pytest
from fmpy import simulate_fmu

from fltrack.testing import FmuRunner, refused_initialization

DISCARD = 2


@pytest.mark.parametrize("values, words", [
    ({"pole": -1.0}, ["parameter 'pole'", "must be > 0"]),
    ({"k_Omega": 0.0}, ["parameter 'k_Omega'", "zero dynamics"]),
    ({"Rd[1,1]": 0.5}, ["parameter 'Rd'", "not a rotation"]),
    ({"M0": 0.0}, ["parameter 'M0'", "must be > 0"]),
])
def test_bad_parameters_are_named_and_the_fmu_refuses_to_step(fmus, values, words):
    msgs, status, _ = refused_initialization(fmus["rigidbody_controller"], values, "bad_param")
    assert all(w in msgs for w in words), msgs
    assert status == DISCARD


def test_force_and_torque_feed_through(fmus):
    """A changed position changes the force at once (no step), a changed attitude the torque;
    the integral (the state) changes only with a step, by h y."""
    r = FmuRunner(fmus["rigidbody_controller"], "feedthrough")
    r.init()
    F0, tau0, yI0 = r.get("force_body[3]", "torque_body[2]", "yI[1]")
    r.set_many({"o_world[1]": 1.0, "R[1,1]": 0.0, "R[1,3]": 1.0, "R[3,1]": -1.0, "R[3,3]": 0.0})
    F1, tau1, yI1, eR2 = r.get("force_body[3]", "torque_body[2]", "yI[1]", "attitude_error[2]")
    assert F1 != F0 and tau1 != tau0 and yI1 == yI0
    # 90 degrees about e2: e_R = (0, 1, 0), tau = -k_R e_R; F = R^T (-M0 a1 y), a1 = 3 p^2 = 12
    assert eR2 == 1.0 and tau1 == -4.0 and F1 == -12.0
    assert r.step(0.5) == 0
    assert r.get("yI[1]") == [0.5]
    r.free()


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmi3_bad_stiffness_stops_the_run_with_a_message(fmus3, fmi_type):
    log = []
    with pytest.raises(Exception):
        with redirect_stdout(StringIO()):
            simulate_fmu(str(fmus3["rigidbody_controller"]), fmi_type=fmi_type, stop_time=1.0,
                         start_values={"k_R": -1.0}, debug_logging=True,
                         logger=lambda env, s, c, m: log.append((s, m.decode())))
    errors = [m for s, m in log if s == 3]
    assert errors and "parameter 'k_R'" in errors[0]
