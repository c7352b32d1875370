"""FMU-level tests of the controller: the singular law and bad gains reach the host."""
import math

from fltrack.testing import FmuRunner

DISCARD = 2


def test_thrust_going_to_zero_stops_with_time_and_value(fmus):
    """No gravity and a target at the vehicle: the law drives the thrust to zero, where it is
    singular.  The FMU stops with a message naming the thrust, its value and the time (|f|
    below f_min at a step, or f changing sign within one), and its outputs stay finite."""
    r = FmuRunner(fmus["controller"], "singular")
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
    outs = r.get("thrust", "torque_body[1]", "torque_body[2]", "torque_body[3]", "y[1]")
    assert all(math.isfinite(v) for v in outs)
    assert r.terminated() == (0, True)
    r.free()


def test_non_hurwitz_coefficients_are_rejected(fmus):
    r = FmuRunner(fmus["controller"], "hurwitz")
    r.init(use_coefficients=True, a0=1.0, a1=1.0, a2=1.0, a3=1.0, a4=1.0)
    msg = " ".join(m for _, m in r.messages("error"))
    assert "not Hurwitz" in msg and "a0..a4" in msg
    assert r.step(0.01) == DISCARD
    r.free()


def test_torque_feeds_through_from_the_inputs(fmus):
    """Setting an input changes the torque output at once (direct feedthrough), while the
    thrust (a state) does not change until a step."""
    r = FmuRunner(fmus["controller"], "feedthrough")
    r.init()
    f0, t0 = r.get("thrust", "torque_body[1]")
    r.set_many({"target_pos[2]": 1.0})
    f1, t1 = r.get("thrust", "torque_body[1]")
    assert f1 == f0 and t1 != t0
    r.free()
