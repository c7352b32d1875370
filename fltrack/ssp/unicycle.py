"""The unicycle (differential-drive robot) loop's values and cases (docs/vehicles.md,
"## Unicycle").  ``fltrack systems`` writes scenarios/unicycle/ from them.

Reference: a circle in the x-y plane, the planar exosystem's helix with no climb,
o_r = (r cos w t, r sin w t): speed r w = 1 m/s, heading rate w = 0.5 rad/s, period 4 pi s.
The exosystem starts on it (position, velocity, acceleration and jerk of o_r at t = 0), so
the target never asks the robot to stop.

Initial speed (choice): the controller's dynamic extension is singular at zero forward
speed, so the robot starts moving at the reference speed v0 = r w = 1 m/s, heading along the
circle (theta0 = pi/2), 0.3 m outside it: a transient that keeps v far from v_min
(its smallest value in the nominal run is measured by system_tests/test_vehicle_unicycle.py).
"""
import math

from .vehicle_base import TARGET, Vehicle, register, vector_values

#: the circle: radius (m) and angular rate (rad/s)
RADIUS, RATE = 2.0, 0.5
#: the initial offset of the robot from the target, outward (m)
OFFSET = 0.3
#: the disturbed case's unknown force per unit mass (world, m/s2) and yaw moment per unit
#: inertia (rad/s2)
DIST_ACCEL, DIST_ANGACCEL = (0.3, 0.2), 0.2

r, w = RADIUS, RATE
DEFAULTS = {
    "plant": {
        "M": 1.0, "J": 1.0, **vector_values("o0_world", (r + OFFSET, 0.0)),
        "theta0": math.pi / 2, "v0": r * w, "Omega0": 0.0,
        "b_v": 0.0, "F_roll": 0.0, "v_roll": 0.01, "b_Omega": 0.0, "max_substep": 0.01,
        **vector_values("dist_accel_world", (0.0, 0.0)), "dist_angaccel": 0.0,
    },
    "exosystem": {
        "reference": 4, "ref_radius": r, "ref_rate": w, "ref_phase": 0.0, "ref_climb_rate": 0.0,
        **vector_values("ref_center", (0.0, 0.0, 0.0)),
        # the virtual structure starts on the reference: o_r and its derivatives 1-3 at t = 0
        **vector_values("oV0_world", (r, 0.0, 0.0)),
        **vector_values("VV0_world", (0.0, r * w, 0.0)),
        **vector_values("chiV0_world", (-r * w * w, 0.0, 0.0)),
        **vector_values("chiV0_rate_world", (0.0, -r * w ** 3, 0.0)),
    },
    "controller": {
        "M0": 1.0, "J0": 1.0, "pole": 2.0,
        "F0": 0.0,   # the circle at constant speed needs no forward force (no friction)
        **vector_values("yI0", (0.0, 0.0)), "v_min": 0.05, "max_substep": 0.01,
    },
}

DISTURBED = {**{f"plant.{k}": v for k, v in vector_values("dist_accel_world", DIST_ACCEL).items()},
             "plant.dist_angaccel": DIST_ANGACCEL}


def figure8():
    """The figure-eight (Gerono lemniscate) o_r = r (sin w t, sin(2 w t) / 2) of the same r
    and w, the exosystem on it at t = 0 (o_r = 0, o_r' = r w (1, 1), o_r'' = 0,
    o_r''' = -r w^3 (1, 4)); the robot 0.3 m to its right, heading along it (pi/4) at its
    speed r w sqrt(2).  Its speed r w sqrt(cos^2 + cos^2 2) never drops below
    r w sqrt(7/16) = 0.66 m/s: the extension stays regular."""
    off = OFFSET / math.sqrt(2.0)
    exo = {**vector_values("oV0_world", (0.0, 0.0, 0.0)),
           **vector_values("VV0_world", (r * w, r * w, 0.0)),
           **vector_values("chiV0_world", (0.0, 0.0, 0.0)),
           **vector_values("chiV0_rate_world", (-r * w ** 3, -4.0 * r * w ** 3, 0.0))}
    return {"exosystem.reference": 3, **{f"exosystem.{k}": v for k, v in exo.items()},
            **{f"plant.{k}": v for k, v in vector_values("o0_world", (off, -off)).items()},
            "plant.theta0": math.pi / 4, "plant.v0": r * w * math.sqrt(2.0)}


def cases():
    """{case: {"component.variable": value}}: nominal; constant unknown disturbances;
    M = 2 M0 and J = 2 J0 with those disturbances (as the quadrotor's case (iii)); the
    nominal loop on the figure-eight; a 1 m start with actuator limits, without and with
    anti-windup."""
    return {"nominal": {"plant.M": 1.0, "plant.J": 1.0},
            "disturbed": {"plant.M": 1.0, "plant.J": 1.0, **DISTURBED},
            "mismatch": {"plant.M": 2.0, "plant.J": 2.0, **DISTURBED},
            "figure8": {"plant.M": 1.0, "plant.J": 1.0, **figure8()},
            "saturated": saturated(0), "saturated_aw": saturated(1)}


#: the systems of the cases that set optional variables (vehicles.vehicle_systems): the
#: limits' cases on scenarios/unicycle_saturated/, the others on scenarios/unicycle/
SYSTEMS = {"saturated": "saturated", "saturated_aw": "saturated"}


#: the saturation cases' limits (plant and controller alike): the 1 m start needs 2.1 N and
#: 36 N m at its peak without limits (measured); the box is a quarter of the force, a
#: twelfth of the torque
FORCE_LIMIT, TORQUE_LIMIT = 0.5, 3.0


def saturated(anti_windup):
    """The robot 1 m outside the circle (instead of 0.3 m) with the actuator limits
    +-FORCE_LIMIT, +-TORQUE_LIMIT on, anti-windup off (0) or on (1)."""
    lim = {"force_min": -FORCE_LIMIT, "force_max": FORCE_LIMIT, "torque_max": TORQUE_LIMIT}
    return {"plant.M": 1.0, "plant.J": 1.0, "plant.o0_world[1]": r + 1.0, "plant.limits": True,
            **{f"plant.{k}": v for k, v in lim.items()},
            **{f"controller.{k}": v for k, v in lim.items()},
            "controller.anti_windup": anti_windup}


#: the vehicle table's entry (fltrack/ssp/vehicles.py)
UNICYCLE = register(
    Vehicle("unicycle", plant="unicycle_plant", controller="unicycle_controller",
            dimension=2, measurements=("o_world", "R", "v_world", "Omega"),
            commands=("force", "torque"), target=TARGET[:4], force="force", torque="torque",
            defaults=DEFAULTS, nominal="unicycle_nominal",
            description="Differential-drive robot (unicycle, no-slip) tracking a circle"),
    cases, SYSTEMS)
