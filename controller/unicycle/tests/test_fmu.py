"""FMU-level tests of the unicycle controller: the singular law at zero forward speed, bad
parameters, feedthrough, and its FMI 3 variant."""
import math

import pytest
from fmpy import simulate_fmu

from fltrack.testing import FmuRunner, refused_initialization

DISCARD = 2


def test_zero_forward_speed_is_a_named_error_and_the_outputs_stay_finite(fmus):
    """The robot measured at rest: the law is singular (v = 0); the FMU logs the named error
    with the speed, v_min and the time, refuses to step, and keeps finite outputs."""
    r = FmuRunner(fmus["unicycle_controller"], "singular")
    r.init()
    assert r.step(0.01) == 0
    r.set_many({"v_world[1]": 0.0, "v_world[2]": 0.0})
    st = r.step(0.01)
    assert st == DISCARD
    msg = " ".join(m for _, m in r.messages("error"))
    assert ("forward speed |v| = 0 m/s fell below v_min = 0.05 m/s at t = 0.01 s" in msg
            and "singular at zero forward speed" in msg), msg
    assert all(math.isfinite(v) for v in r.get("force", "torque", "force_rate", "y[1]"))
    r.free()


def test_a_lateral_velocity_is_not_a_forward_speed(fmus):
    """v = e1 . v_world: moving sideways (heading pi/2 in R, velocity along world e1) is
    zero forward speed, the singularity."""
    r = FmuRunner(fmus["unicycle_controller"], "sideways")
    r.init(**{"R[1,1]": 0.0, "R[1,2]": -1.0, "R[2,1]": 1.0, "R[2,2]": 0.0})
    assert "fell below v_min" in " ".join(m for _, m in r.messages("error"))
    assert r.step(0.01) == DISCARD
    r.free()


@pytest.mark.parametrize("values, words", [
    ({"pole": -1.0}, ["parameter 'pole'", "must be > 0"]),
    ({"v_min": 0.0}, ["parameter 'v_min'", "singular at v = 0"]),
    ({"J0": 0.0}, ["parameter 'J0'", "nominal yaw inertia must be > 0"]),
])
def test_bad_parameters_are_named(fmus, values, words):
    msgs, status, _ = refused_initialization(fmus["unicycle_controller"], values, "bad")
    assert all(w in msgs for w in words), msgs
    assert status == DISCARD


def test_torque_feeds_through_and_force_is_a_state(fmus):
    r = FmuRunner(fmus["unicycle_controller"], "feedthrough")
    r.init()
    f0, t0 = r.get("force", "torque")
    r.set_many({"target_pos[2]": 1.0})
    f1, t1 = r.get("force", "torque")
    assert f1 == f0 and t1 != t0
    r.free()


@pytest.mark.parametrize("kind", ["CoSimulation", "ModelExchange"])
def test_fmi3_integrates_the_extension_and_the_integral(fmus3, kind):
    """Inputs held at their starts (robot at the origin moving along e1 at 1 m/s, target at
    rest at the origin): y = 0, y' = (1, 0), y'' = (F/M0, 0), so F' = -M0 (a3 F/M0 + a2),
    F(t) = -(a2 M0 / a3)(1 - exp(-a3 t)) and int(y) stays 0."""
    res = simulate_fmu(fmus3["unicycle_controller"], fmi_type=kind, stop_time=1.0,
                       step_size=0.01, output_interval=0.25, relative_tolerance=1e-9,
                       output=["force", "yI[1]", "yI[2]"])
    p = 2.0
    a2, a3 = 6 * p ** 2, 4 * p
    for row in res:
        exact = -(a2 / a3) * (1 - math.exp(-a3 * row["time"]))
        assert row["force"] == pytest.approx(exact, abs=1e-6)
        assert row["yI[1]"] == 0.0 and row["yI[2]"] == 0.0
