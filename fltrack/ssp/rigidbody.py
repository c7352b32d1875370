"""The fully actuated rigid body's loop (an underwater vehicle without added mass): its
common values and cases (docs/vehicles.md, "Fully actuated rigid body").

The vehicle starts at rest at (1, -1, 0.5) m, tilted 150 degrees (about (1, 2, 2) / 3) away
from the desired attitude R_d = I, and tracks a descending helix of radius 5 m at 0.2 rad/s
(1 turn in 31.4 s, 0.1 m/s down) around (0, 0, -5) m; the virtual structure starts at rest
at the origin, so y(0) = (1, -1, 0.5) m, y'(0) = 0.  Neutral buoyancy (B = M g, g = 9.81 m/s^2), linear drag d = (0.5, 0.5, 1)
kg/s known to the controller.  Cases:

* ``nominal``: the nominal model, no disturbance;
* ``disturbed``: a constant current Delta_chi = (0.3, -0.2, 0.1) m/s^2 and a moment
  Delta_T = (0.2, 0.2, 0.2) rad/s^2 (the position error goes to zero; the attitude settles
  at k_R e_R = I Delta_T);
* ``mismatch``: M = 2 M0, I = 2 I0, d = 2 d0 (so the vehicle is 9.81 N heavier than
  neutral) and the current of ``disturbed``: a bounded error (docs/vehicles.md states it);
* ``general``: the generalized problem (1): the virtual structure turns at 0.2 rad/s about
  e3 and the target is its point b_r, moving from (2, 0, 0) to (3, 1, 0) m during [5, 10] s;
* ``saturated``, ``saturated_aw``: the actuators saturate at +-3 N per body axis and the
  vehicle starts 10 m further out along e1, without and with anti-windup (conditional
  integration, docs/actuators.md).
"""
import math

from ..geometry import exp_so3
from .vehicle_base import TARGET, Vehicle, register, vector_values


def _mat(name, m):
    return {f"{name}[{i + 1},{j + 1}]": float(m[3 * i + j]) for i in range(3) for j in range(3)}


def _inertia(name, diag):
    return {f"{name}[1,1]": diag[0], f"{name}[2,2]": diag[1], f"{name}[3,3]": diag[2],
            f"{name}[1,2]": 0.0, f"{name}[1,3]": 0.0, f"{name}[2,3]": 0.0}


def _prefixed(comp, values):
    return {f"{comp}.{k}": v for k, v in values.items()}


G = 9.81
M0 = 1.0
I0 = (1.0, 1.0, 2.0)
D0 = (0.5, 0.5, 1.0)
#: initial attitude: 150 degrees about (1, 2, 2) / 3 from R_d = I
R0 = exp_so3(tuple(math.radians(150.0) * c / 3.0 for c in (1.0, 2.0, 2.0)))
#: the helix: centre, radius, rate, climb rate (exosystem reference 4)
HELIX = {"reference": 4, **vector_values("ref_center", (0.0, 0.0, -5.0)), "ref_radius": 5.0,
         "ref_rate": 0.2, "ref_phase": 0.0, "ref_climb_rate": -0.1}
#: the vehicle's start, 1.5 m from the virtual structure's (the origin)
O0 = (1.0, -1.0, 0.5)
CURRENT = (0.3, -0.2, 0.1)
MOMENT = (0.2, 0.2, 0.2)

DEFAULTS = {
    "plant": {
        "M": M0, **_inertia("I", I0), "g": G, "buoyancy": M0 * G, **vector_values("drag_body", D0),
        **vector_values("o0_world", O0), **_mat("R0", R0),
        **vector_values("V0_body", (0.0, 0.0, 0.0)), **vector_values("Omega0_body", (0.0, 0.0, 0.0)),
        "max_substep": 0.01,
        **vector_values("dist_accel_world", (0.0, 0.0, 0.0)),
        **vector_values("dist_angaccel_body", (0.0, 0.0, 0.0)),
    },
    "exosystem": {
        "k1": 10.0, "k2": 10.0, "kv": 0.5, "kp": 0.5, **HELIX,
        # choice (as for the quadrotor): the virtual structure starts at rest at the vehicle
        **vector_values("oV0_world", (0.0, 0.0, 0.0)),
    },
    "controller": {
        "M0": M0, "g": G, "buoyancy0": M0 * G, **vector_values("drag0_body", D0),
        "pole": 2.0, "k_R": 4.0, "k_Omega": 4.0, **_mat("Rd", (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)),
        **vector_values("yI0", (0.0, 0.0, 0.0)),
    },
}


def _disturbances(current, moment):
    return _prefixed("plant", {**vector_values("dist_accel_world", current),
                               **vector_values("dist_angaccel_body", moment)})


def mismatch_values(factor=2.0):
    """M = factor M0, I = factor I0, d = factor d0 (buoyancy unchanged)."""
    return _prefixed("plant", {"M": factor * M0, **_inertia("I", tuple(factor * i for i in I0)),
                               **vector_values("drag_body", tuple(factor * d for d in D0))})


def general_values():
    b0 = (2.0, 0.0, 0.0)
    return {**_prefixed("exosystem", {"Rr_rate": 0.2, **vector_values("Rr_axis", (0.0, 0.0, 1.0)),
                                      **vector_values("br0", b0),
                                      **vector_values("br1", (3.0, 1.0, 0.0)),
                                      "br_t0": 5.0, "br_duration": 5.0, **vector_values("bV0", b0)}),
            **_prefixed("plant", vector_values("o0_world", tuple(a + b for a, b in zip(b0, O0))))}


#: the saturation cases: the force box +-3 N per body axis (3 m/s^2 for M = 1 kg; the helix
#: needs 0.2 N plus 0.5 N of drag), the vehicle 10 m further out along e1
FORCE_MAX = 3.0
SATURATED_OFFSET = (10.0, 0.0, 0.0)


def saturated_values(anti_windup):
    box = vector_values("force_max", (FORCE_MAX,) * 3)
    start = tuple(a + b for a, b in zip(O0, SATURATED_OFFSET))
    return {**_prefixed("plant", {"limits": True, **box, **vector_values("o0_world", start)}),
            **_prefixed("controller", {"anti_windup": anti_windup, **box})}


def cases():
    """{case: {"component.variable": value}}: the .ssv files of scenarios/rigidbody/."""
    none = _disturbances((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return {"nominal": dict(none),
            "disturbed": _disturbances(CURRENT, MOMENT),
            "mismatch": {**_disturbances(CURRENT, (0.0, 0.0, 0.0)), **mismatch_values(2.0)},
            "general": {**none, **general_values()},
            "saturated": {**none, **saturated_values(0)},
            "saturated_aw": {**none, **saturated_values(1)}}


#: the systems of the cases that set optional variables (vehicles.vehicle_systems):
#: scenarios/rigidbody_general/ (turning frame, offset), scenarios/rigidbody_saturated/
#: (the limits); the others on scenarios/rigidbody/
SYSTEMS = {"general": "general", "saturated": "saturated", "saturated_aw": "saturated"}


#: the vehicle table's entry (fltrack/ssp/vehicles.py)
RIGIDBODY = register(
    Vehicle("rigidbody", plant="rigidbody_plant", controller="rigidbody_controller",
            dimension=3, measurements=("o_world", "R", "v_world", "Omega_body"),
            commands=("force_body", "torque_body"), target=TARGET[0:3], force="force_body",
            torque="torque_body", defaults=DEFAULTS,
            description=("A fully actuated rigid body (an underwater vehicle without added "
                         "mass) tracking a descending helix"),
            nominal="rigidbody_nominal"),
    cases, SYSTEMS)
