"""The planar vehicle's loops: VEHICLES["pvtol"] (gravity, g = 1 as in Section IV) and
VEHICLES["hovercraft"] (the same blocks, g = 0, linear drag), their values and cases.

The paper gives no planar simulation; the values transfer Section IV to the plane
(docs/vehicles.md, "## PVTOL and hovercraft"): M0 = 1, J0 = 1, g = 1, (s + 5)^5, the
exosystem's gains k1 = k2 = 10, kv = kp = 0.5, the vehicle starting upside down at rest at
(-50, -50) m with f(0) = 1.5 g M, the disturbances Delta_chi = (2 g, 0), Delta_T = 2 and the
mismatch M = 2 M0, J = 2 J0 of cases (ii)-(iii).  The reference is the circle of radius
50 m at 1 rad/s in the plane (the exosystem's helix without climb, o_r = 50 (cos t, sin t)):
(27) itself is not planar.
"""
import math

from .vehicle_base import TARGET, Vehicle, register, vector_values

#: plant outputs measured by the controller, and the controller's commands to the plant
MEASUREMENTS = ("o_world", "R", "v_world", "omega")
COMMANDS = ("thrust", "torque")

#: the exosystem's helix reference kind (a circle when it does not climb)
HELIX, FIGURE8 = 4, 3
START = (-50.0, -50.0)


def _exosystem(start=START):
    return {"k1": 10.0, "k2": 10.0, "kv": 0.5, "kp": 0.5,
            "reference": HELIX, "ref_climb_rate": 0.0, **vector_values("ref_center", (0.0, 0.0, 0.0)),
            "ref_radius": 50.0, "ref_rate": 1.0, "ref_phase": 0.0,
            # choice (as the quadrotor's): the virtual structure starts at rest at the vehicle
            **vector_values("oV0_world", (*start, 0.0)), **vector_values("VV0_world", (0.0, 0.0, 0.0)),
            **vector_values("chiV0_world", (0.0, 0.0, 0.0)),
            **vector_values("chiV0_rate_world", (0.0, 0.0, 0.0))}


#: the PVTOL's values common to its cases
PVTOL = {
    "plant": {"M": 1.0, "J": 1.0, "g": 1.0, **vector_values("drag_body", (0.0, 0.0)),
              # tilted 135 degrees (upside down exactly is nearly singular: docs/vehicles.md)
              **vector_values("o0_world", START), "theta0": 0.75 * math.pi,
              **vector_values("v0_world", (0.0, 0.0)), "omega0": 0.0, "max_substep": 0.01,
              **vector_values("dist_accel_world", (0.0, 0.0)), "dist_angaccel": 0.0},
    "exosystem": _exosystem(),
    "controller": {"M0": 1.0, "J0": 1.0, "g": 1.0, "drag0": 0.0, "pole": 5.0,
                   "use_coefficients": False,
                   "f0": 1.5,    # as the paper's quadrotor: f(0)/M = 1.5 g
                   "f0_rate": 0.0, **vector_values("yI0", (0.0, 0.0)), "f_min": 1e-3,
                   "max_substep": 0.01},
}

#: the hovercraft's: no gravity, linear drag 0.2 1/s along both body axes (known to the
#: controller), facing east (body e2, the thrust axis, along world e1) with f(0) = 1.5 M N
HOVERCRAFT = {
    "plant": {**PVTOL["plant"], "g": 0.0, **vector_values("drag_body", (0.2, 0.2)),
              "theta0": -0.5 * math.pi},
    "exosystem": _exosystem(),
    "controller": {**PVTOL["controller"], "g": 0.0, "drag0": 0.2, "f0": 1.5},
}


def _plant(values):
    return {f"plant.{k}": v for k, v in values.items()}


UNDISTURBED = _plant({**vector_values("dist_accel_world", (0.0, 0.0)), "dist_angaccel": 0.0})
#: Section IV's disturbances in the plane: Delta_chi = (2 g, 0), Delta_T = 2
DISTURBED = _plant({**vector_values("dist_accel_world", (2.0, 0.0)), "dist_angaccel": 2.0})


#: pvtol_mismatch with actuator limits (as the quadrotor's case_iii_limited, docs/actuators.md):
#: the thrust box [0.1 M g, 2 M g_earth] (2x hover thrust of a real vehicle), |tau| <= l f_max
#: with the arm l = sqrt(2 J/M); the circle at 0.1 rad/s (at 1 rad/s it needs r w^2 = 50 m/s^2)
#: centred so that it starts at the vehicle (the paper's start 112 m away needs ~50 m/s^2)
LIMITED_THRUST = (0.2, 2.0 * 2.0 * 9.81)
LIMITED_TORQUE = math.sqrt(2.0 * 2.0 / 2.0) * LIMITED_THRUST[1]
LIMITED_RATE = 0.1
LIMITED_CENTER = (START[0] - 50.0, START[1], 0.0)


def limited_case(anti_windup):
    """pvtol_mismatch with the plant's limits and, if anti_windup, the controller's
    conditional integration with the same (nominal) limits."""
    limits = {"thrust_min": LIMITED_THRUST[0], "thrust_max": LIMITED_THRUST[1],
              "torque_max": LIMITED_TORQUE}
    return {**_loop_cases()["mismatch"],
            "plant.limits": True, **{f"plant.{k}": v for k, v in limits.items()},
            "exosystem.ref_rate": LIMITED_RATE,
            **{f"exosystem.{k}": v for k, v in vector_values("ref_center", LIMITED_CENTER).items()},
            "controller.anti_windup": 1 if anti_windup else 0,
            **{f"controller.{k}": v for k, v in limits.items()}}


def cases():
    """The parameter sets of scenarios/pvtol: nominal, disturbed (Delta_chi, Delta_T),
    mismatch (M = 2 M0, J = 2 J0 with the disturbances; f(0) = 1.5 g M), and mismatch with
    actuator limits, without (limited) and with (limited_aw) anti-windup."""
    return {**_loop_cases(), "limited": limited_case(False), "limited_aw": limited_case(True)}


#: the systems of the cases that set optional variables (vehicles.vehicle_systems): the
#: limits' cases on scenarios/pvtol_limited/, the others on scenarios/pvtol/
SYSTEMS = {"limited": "limited", "limited_aw": "limited"}


def _loop_cases():
    nominal = {"plant.M": 1.0, "plant.J": 1.0, **UNDISTURBED, "controller.f0": 1.5}
    return {"nominal": nominal,
            "disturbed": {**nominal, **DISTURBED},
            "mismatch": {**nominal, **DISTURBED, "plant.M": 2.0, "plant.J": 2.0,
                         "controller.f0": 3.0}}


def hovercraft_cases():
    """The parameter sets of scenarios/hovercraft: nominal (the controller knows the drag) on
    the circle, and figure8: the exosystem's figure-eight o_r = (50 sin wt, 25 sin 2wt) at
    w = 0.5 rad/s.  At the eight's crossing the acceleration is 0 and the thrust only
    balances the drag: f = M c |v| (docs/vehicles.md)."""
    nominal = {"plant.M": 1.0, "plant.J": 1.0, **UNDISTURBED}
    return {"nominal": nominal,
            "figure8": {**nominal, "exosystem.reference": FIGURE8, "exosystem.ref_rate": 0.5}}


# ------------------------------------------------------------------ the vehicle table's entries
#: the PVTOL and the hovercraft: the same blocks and wiring, other values
_PLANAR = dict(plant="pvtol_plant", controller="pvtol_controller", dimension=2,
               measurements=MEASUREMENTS, commands=COMMANDS, target=TARGET,
               force="thrust", torque="torque")
PVTOL_VEHICLE = register(
    Vehicle("pvtol", **_PLANAR, defaults=PVTOL,
            description=("planar VTOL (SE(2), one thrust along body e2, g = 1) tracking a "
                         "circle of 50 m at 1 rad/s from a 135 degree tilt"),
            nominal="pvtol_nominal"),
    cases, SYSTEMS)
HOVERCRAFT_VEHICLE = register(
    Vehicle("hovercraft", **_PLANAR, defaults=HOVERCRAFT,
            description=("hovercraft: the planar vehicle with g = 0 and linear drag "
                         "0.2 1/s, tracking a circle of 50 m at 1 rad/s"),
            nominal="hovercraft_nominal"),
    hovercraft_cases)
