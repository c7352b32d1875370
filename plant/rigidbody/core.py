"""Rigid-body plant core: a fully actuated rigid body on SO(3) x R^3.  No FMI here.

State x (18): R (9, row-major, body-to-world), o (3, world), V (3, body), Omega (3, body).
Inputs u (12): force F (3, body), torque tau (3, body), Delta_chi (3, world), Delta_T (3, body).

    dR/dt     = R Omega^                                                        (2)
    do/dt     = R V                                                             (3)
    dV/dt     = -Omega x V + (F - d o V) / M + R^T (Delta_chi + (B / M - g) e3)  (4)
    dOmega/dt = I^-1 (I Omega x Omega + tau) + Delta_T                          (5)

(4) is the paper's V' = -Omega^ V + chi_u + chi_c + R^T Delta_chi with the control force
chi_u = F / M spanning all three directions (Section II, point I: fully actuated in
translation) and the modelled force chi_c = R^T (B / M - g) e3 - d o V / M: weight M g and
buoyancy B along the world vertical (both act at the centre of mass: no righting moment),
linear drag -d_i V_i along each body axis (d o V is the element-wise product).  Added mass
is not modelled.  (2), (3), (5), the RKMK4 step and the ModelCore methods are
fltrack.rigid_body's (RigidBodyCore), shared with the quadrotor plant.

With ``limits`` the actuators saturate (docs/actuators.md's pattern, with a symmetric box per
body axis): F and tau above are the applied values, F_i clipped to +-force_max[i], tau_i to
+-torque_max[i]; without it (the default) they are the commands, unchanged.
"""
from .. import rigid_body
from ..actuators import BIG, saturate
from ..contract import Params
from ..geometry import not_, select
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


def check_box_limits(p):
    """force_max[i] > 0 and torque_max[i] > 0 (else a ParameterError naming it), checked
    whether or not the limits are on (the rigid-body controller checks its nominal ones so)."""
    for i in (1, 2, 3):
        for name, what, unit in (("force_max", "force", "N"), ("torque_max", "torque", "N.m")):
            n = f"{name}[{i}]"
            p.check(n, not_(p[n] > 0.0), f"{what} limit must be > 0 {unit}, got ", True)


def box_limits(p):
    """(force_max[1..3], torque_max[1..3]) from the (checked) parameters."""
    return tuple(p[f"{name}[{i}]"] for name in ("force_max", "torque_max") for i in (1, 2, 3))


class RigidBodyPlantCore(rigid_body.RigidBodyCore):
    interface = INTERFACE
    n_states = N_STATES
    #: the commands force_body (3), torque_body (3): output as applied after the state outputs
    N_COMMANDS = 6

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "limits"])
        p.positive("M", "mass", "kg")
        p.inertia("I", "inertia tensor")
        p.check("buoyancy", not_(p["buoyancy"] >= 0.0), "buoyancy must be >= 0 N, got ", show=True)
        for i in (1, 2, 3):
            name = f"drag_body[{i}]"
            p.check(name, not_(p[name] >= 0.0), "drag coefficient must be >= 0 kg/s (a negative "
                    "one feeds energy in), got ", show=True)
        p.rotation("R0", "initial attitude", rigid_body.R0_TOLERANCE)
        p.positive("max_substep", "the substep", "s")
        check_box_limits(p)
        self._setup(p)

    def _setup(self, p):
        """The core's constants from the (checked) parameters p (a contract.Params)."""
        self.M = p["M"]
        #: the net vertical acceleration (B / M - g) e3 of buoyancy and weight, world frame
        self.lift = p["buoyancy"] / self.M - p["g"]
        self.d_over_M = tuple(d / self.M for d in p.vec("drag_body"))
        self._setup_state(p)
        # a condition (a Python bool for floats: the float path skips the saturation)
        self.limits = p["limits"] != 0
        self.lim = box_limits(p)

    def applied(self, u):
        """u with the force and torques replaced by the applied (saturated) values if limits;
        u itself otherwise.  Traced (limits a condition), the box is selected, not the result:
        [-BIG, BIG] clips no finite command, and a -0.0 command stays -0.0 in C
        (actuators.applied's rule; docs/compiled.md)."""
        if self.limits is False:
            return u
        on = self.limits
        return [saturate(c, select(on, -m, -BIG), select(on, m, BIG))
                for c, m in zip(u[0:6], self.lim)] + list(u[6:])

    # ----------------------------------------------------------------- equations
    def _rates(self, R, V, W, u):
        """(do/dt, dV/dt, dOmega/dt) of eqs. (3)-(5)."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        v1, v2, v3 = V
        w1, w2, w3 = W
        F1, F2, F3, t1, t2, t3, d1, d2, d3, a1, a2, a3 = u
        # (4) dV/dt = -W x V + (F - d o V) / M + R^T (Delta_chi + (B/M - g) e3)
        M = self.M
        k1, k2, k3 = self.d_over_M
        gz = d3 + self.lift
        Vd = (-(w2 * v3 - w3 * v2) + F1 / M - k1 * v1 + r0 * d1 + r3 * d2 + r6 * gz,
              -(w3 * v1 - w1 * v3) + F2 / M - k2 * v2 + r1 * d1 + r4 * d2 + r7 * gz,
              -(w1 * v2 - w2 * v1) + F3 / M - k3 * v3 + r2 * d1 + r5 * d2 + r8 * gz)
        return (rigid_body.world_velocity(R, V), Vd,
                rigid_body.euler(self.I, self.Iinv, W, (t1, t2, t3), (a1, a2, a3)))
