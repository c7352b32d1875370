"""FMU-level tests of the planar controller: the singularity at f = 0 and bad gains reach
the host as named FMI errors (FMI 2.0 and 3.0), never NaN; the torque feeds through."""
import math

import pytest

from fltrack.testing import Fmu3Runner, FmuRunner, refused_initialization

DISCARD = 2


def test_thrust_going_to_zero_stops_with_time_and_value(fmus):
    """A hovercraft (g = 0) with its target held at the vehicle: nothing to push against, the
    law drives the thrust to zero, where it is singular.  The FMU stops with a message naming
    the thrust, its value and the time, and its outputs stay finite."""
    r = FmuRunner(fmus["pvtol_controller"], "singular")
    assert r.init(**{"g": 0.0, "f0": 1.0, "f_min": 0.01}) == [0] * 6
    statuses = []
    for _ in range(400):
        st = r.step(0.01)
        statuses.append(st)
        if st:
            break
    assert statuses[-1] == DISCARD
    msg = " ".join(m for _, m in r.messages("error"))
    assert "thrust" in msg and "singular at f = 0" in msg and "t = " in msg
    assert all(math.isfinite(v) for v in r.get("thrust", "torque", "thrust_rate", "y[1]"))
    assert r.terminated() == (0, True)
    r.free()


def test_thrust_going_to_zero_is_an_fmi3_error(fmus3):
    r = Fmu3Runner(fmus3["pvtol_controller"], "singular3")
    r.init({"g": 0.0, "f0": 1.0, "f_min": 0.01})
    status = 0
    for _ in range(400):
        status = r.step(0.01)[0]
        if status:
            break
    assert status != 0
    assert any("singular at f = 0" in m for m in r.errors()), r.errors()


@pytest.mark.parametrize("values, words", [
    ({"use_coefficients": True, "a0": 1.0, "a1": 1.0, "a2": 1.0, "a3": 1.0, "a4": 1.0},
     ["parameter 'a0..a4'", "not Hurwitz"]),
    ({"drag0": -1.0}, ["parameter 'drag0'", "must be >= 0"]),
    ({"f0": 0.0}, ["parameter 'f0'", "below f_min"]),
    ({"J0": 0.0}, ["parameter 'J0'", "must be > 0"]),
])
def test_bad_parameters_are_named(fmus, values, words):
    msg, status, _ = refused_initialization(fmus["pvtol_controller"], values, "bad")
    assert all(w in msg for w in words), msg
    assert status == DISCARD


def test_torque_feeds_through_from_the_inputs(fmus):
    """Setting an input changes the torque output at once (direct feedthrough), while the
    thrust (a state) does not change until a step."""
    r = FmuRunner(fmus["pvtol_controller"], "feedthrough")
    r.init()
    f0, t0 = r.get("thrust", "torque")
    r.set_many({"target_pos[1]": 1.0})
    f1, t1 = r.get("thrust", "torque")
    assert f1 == f0 and t1 != t0
    r.free()
