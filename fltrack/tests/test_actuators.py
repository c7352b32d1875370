"""Unit tests of the actuator limits and the anti-windup rule (fltrack/actuators.py,
docs/actuators.md): the saturation, the clamped thrust chain, the integrator's push, the
parameter checks, and their use in the plant and controller cores."""
import math

import pytest

from fltrack import actuators
from fltrack.contract import ParameterError, Params
from fltrack.controller.core import ControllerCore
from fltrack.controller.interface import INTERFACE as CONTROLLER
from fltrack.geometry import exp_so3
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE as PLANT


def test_saturate_clips_to_the_box_and_keeps_nan():
    assert [actuators.saturate(v, -1.0, 2.0) for v in (-5.0, -1.0, 0.3, 2.0, 7.0)] == \
        [-1.0, -1.0, 0.3, 2.0, 2.0]
    assert math.isnan(actuators.saturate(math.nan, -1.0, 2.0))


def test_applied_is_the_command_itself_when_off():
    lim = (0.5, 2.0, (0.1, 0.2, 0.3))
    f, t = 7.0, (-1.0, 0.15, 1.0)
    assert actuators.applied(False, f, t, lim) == (7.0, (-1.0, 0.15, 1.0))
    assert actuators.applied(True, f, t, lim) == (2.0, (-0.1, 0.15, 0.3))
    assert actuators.applied(True, 0.1, t, lim)[0] == 0.5


@pytest.mark.parametrize("f, fd, fdd, want", [
    (1.0, 3.0, 4.0, (3.0, 4.0)),              # inside the box: the law's chain
    (2.0, 3.0, 4.0, (0.0, -10.0 * 3.0)),      # at the top, moving out: f stops, fd decays
    (2.5, 3.0, -4.0, (0.0, -4.0 - 30.0)),     # beyond it, the law pulls back: fd follows
    (2.0, -3.0, 4.0, (-3.0, 4.0)),            # at the top, moving back in: the law's
    (0.5, -1.0, -4.0, (0.0, 10.0)),           # at the bottom, moving out: fd decays
    (0.5, -1.0, 6.0, (0.0, 6.0 + 10.0)),      # ... and the law pushes back in
])
def test_clamped_chain(f, fd, fdd, want):
    assert actuators.clamped_chain(f, fd, fdd, 0.5, 2.0, 10.0) == want


def test_project_chain():
    assert actuators.project_chain(2.3, 1.0, 0.5, 2.0) == (2.0, 0.0)    # back, rate removed
    assert actuators.project_chain(2.3, -1.0, 0.5, 2.0) == (2.0, -1.0)  # moving in: kept
    assert actuators.project_chain(0.2, -1.0, 0.5, 2.0) == (0.5, 0.0)
    assert actuators.project_chain(1.0, 5.0, 0.5, 2.0) == (1.0, 5.0)


def test_pushes_out():
    assert actuators.pushes_out(2.0, 0.1, -2.0, 2.0)
    assert not actuators.pushes_out(2.0, -0.1, -2.0, 2.0)
    assert actuators.pushes_out(-2.5, -0.1, -2.0, 2.0)
    assert not actuators.pushes_out(1.9, 5.0, -2.0, 2.0)


def _plant(**kw):
    return {**{n: PLANT.var(n).start for n in PLANT.parameters}, **kw}


def _controller(**kw):
    return {**{n: CONTROLLER.var(n).start for n in CONTROLLER.parameters}, **kw}


@pytest.mark.parametrize("core, params, name, text", [
    (PlantCore, _plant(thrust_max=0.0), "thrust_max",
     "must be > thrust_min (the actuator's box [thrust_min, thrust_max] is empty), got 0.0"),
    (PlantCore, _plant(**{"torque_max[2]": -1.0}), "torque_max[2]",
     "torque limit must be > 0 N.m, got -1.0"),
    (ControllerCore, _controller(anti_windup=2), "anti_windup",
     "unknown anti-windup mode 2; choose 0 (off), 1 (conditional integration)"),
    (ControllerCore, _controller(thrust_min=3.0, thrust_max=3.0), "thrust_max", "got 3.0"),
    (ControllerCore, _controller(anti_windup=1, thrust_min=0.0), "thrust_min",
     "must be >= f_min, got 0.0"),
])
def test_bad_limits_are_named_errors(core, params, name, text):
    with pytest.raises(ParameterError) as err:
        core(params)
    assert err.value.name == name and text in str(err.value), str(err.value)


def test_a_plant_with_limits_integrates_the_clipped_commands():
    p = _plant(limits=True, thrust_min=0.5, thrust_max=2.0, **{"torque_max[1]": 0.1,
               "torque_max[2]": 0.2, "torque_max[3]": 0.3})
    limited, free = PlantCore(p), PlantCore(_plant())
    x = limited.initial_state()
    x[15:18] = [0.3, -0.2, 0.5]
    u = [5.0, -1.0, 0.15, 1.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
    clipped = [2.0, -0.1, 0.15, 0.3] + u[4:]
    assert limited.derivatives(0.0, x, u) == free.derivatives(0.0, x, clipped)
    assert limited.step(0.0, 0.05, x, u) == free.step(0.0, 0.05, x, clipped)
    y = dict(zip(PLANT.outputs, limited.outputs(0.0, x, u)))
    assert [y["thrust_applied"]] + [y[f"torque_applied_body[{i}]"] for i in (1, 2, 3)] == \
        clipped[0:4]


def _inputs(R, o=(0.0, 0.0, 0.0)):
    return list(o) + list(R) + [0.0] * 6 + [0.0] * 15


def test_anti_windup_off_is_the_plain_law():
    """anti_windup = 0 takes the plain path (the same numbers as a controller without the
    option); with anti_windup = 1 and the state inside the box and the torques below their
    limits, the rates are the plain ones too."""
    R = exp_so3((0.1, -0.2, 0.05))
    u = _inputs(R, o=(0.3, -0.2, 0.1))
    x = [1.2, 0.1, 0.01, -0.02, 0.03]
    plain = ControllerCore(_controller())
    aw = ControllerCore(_controller(anti_windup=1, thrust_min=0.1, thrust_max=50.0,
                                    **{f"torque_max[{i}]": 1e6 for i in (1, 2, 3)}))
    d0, d1 = plain.derivatives(0.0, x, u), aw.derivatives(0.0, x, u)
    assert d1 == pytest.approx(d0, rel=1e-15, abs=0.0)
    assert aw.step(0.0, 0.01, x, u) == pytest.approx(plain.step(0.0, 0.01, x, u), rel=1e-13)


def test_the_integrator_stops_while_it_pushes_a_command_out():
    """Hover attitude, the vehicle 1 m below the target (y3 = -1): the integrator asks for
    more thrust (b3 = -M0 a0 y3 > 0).  At the upper thrust limit it stops; at the lower
    one it runs (its push points back in); inside the box it runs."""
    u = _inputs((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), o=(0.0, 0.0, -1.0))
    core = ControllerCore(_controller(anti_windup=1, thrust_min=0.5, thrust_max=2.0))
    at_top = core.derivatives(0.0, [2.0, 0.0, 0.0, 0.0, 0.0], u)
    assert at_top[2:] == [0.0, 0.0, 0.0]
    assert at_top[0] == 0.0 or at_top[0] == pytest.approx(0.0)
    at_bottom = core.derivatives(0.0, [0.5, 0.0, 0.0, 0.0, 0.0], u)
    assert at_bottom[2:] == [0.0, 0.0, -1.0]
    inside = core.derivatives(0.0, [1.0, 0.0, 0.0, 0.0, 0.0], u)
    assert inside[2:] == [0.0, 0.0, -1.0]


def test_a_saturated_torque_stops_the_integrator():
    """A lateral error (y1 = 1) makes the integrator tilt the vehicle: tau_2 (pitch) moves;
    with torque_max[2] below the commanded |tau_2| and the push outward, int(y) stops."""
    u = _inputs((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), o=(1.0, 0.0, 0.0))
    x = [1.0, 0.0, 0.0, 0.0, 0.0]
    free = ControllerCore(_controller(anti_windup=1, thrust_min=0.5, thrust_max=2.0,
                                      **{f"torque_max[{i}]": 1e9 for i in (1, 2, 3)}))
    tau = free.law(0.0, x, u)[1:4]
    assert free.derivatives(0.0, x, u)[2:] == [1.0, 0.0, 0.0]
    tight = ControllerCore(_controller(anti_windup=1, thrust_min=0.5, thrust_max=2.0,
                                       **{"torque_max[1]": 1e9, "torque_max[2]": abs(tau[1]) / 2,
                                          "torque_max[3]": 1e9}))
    # the integrator's push on tau_2 has tau_2's sign here (it adds to the proportional part)
    assert tight.derivatives(0.0, x, u)[2:] == [0.0, 0.0, 0.0]


def test_the_thrust_state_stays_in_the_box_through_a_step():
    """A large upward demand (10 m below the target): without anti-windup f runs past
    thrust_max within 0.5 s; with it, f ends every step in [thrust_min, thrust_max]."""
    u = _inputs((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), o=(0.0, 0.0, -10.0))
    plain = ControllerCore(_controller(f0=1.0))
    aw = ControllerCore(_controller(f0=1.0, anti_windup=1, thrust_min=0.5, thrust_max=2.0))
    xp, xa = plain.initial_state(), aw.initial_state()
    for k in range(50):
        xp = plain.step(0.01 * k, 0.01, xp, u)
        xa = aw.step(0.01 * k, 0.01, xa, u)
        assert 0.5 <= xa[0] <= 2.0
    assert xp[0] > 2.0 and xa[0] == 2.0 and xa[1] == 0.0


def test_params_are_read_through_the_contract():
    p = Params(_plant(limits=True))
    actuators.check_limits(p)
    assert actuators.read_limits(p) == (0.0, 2.0, (1.0, 1.0, 1.0))
