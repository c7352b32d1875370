"""Plant model core: the rigid body of the paper, eqs. (2)-(5).  No FMI here.

State x (18): R (9, row-major, body-to-world), o (3, world), V (3, body), Omega (3, body).
Inputs u (10): thrust f, torque tau (3, body), Delta_chi (3, world), Delta_T (3, body).

    dR/dt     = R Omega^                                              (2)
    do/dt     = R V                                                   (3)
    dV/dt     = -Omega x V + (0, 0, f/M) - g R^T e3 + R^T Delta_chi     (4)
    dOmega/dt = I^-1 (I Omega x Omega + tau) + Delta_T                (5)

(4) is the paper's V' = -Omega^ V + chi_u + chi_c + R^T Delta_chi with chi_u = f e3 / M and
chi_c = -g R^T e3; (5) is I Omega' = I Omega x Omega + tau + I Delta_T, i.e. the paper's
T_u = I^-1 tau written for a general (not necessarily diagonal) inertia tensor.

With ``limits`` the actuators saturate (fltrack/actuators.py, docs/actuators.md): f and tau
above are the applied values, f clipped to [thrust_min, thrust_max] and each tau_i to
+-torque_max[i]; without it (the default) they are the commands, unchanged.

The co-simulation step integrates with the 4th-order Runge-Kutta-Munthe-Kaas method
(RKMK4): R advances only through R exp(theta^), so it stays on SO(3) up to rounding.
(2), (3), (5), the RKMK4 step and the ModelCore methods are fltrack.rigid_body's
(RigidBodyCore), shared with rigidbody_plant.
"""
from .. import actuators, rigid_body
from ..contract import Params
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


class PlantCore(rigid_body.RigidBodyCore):
    interface = INTERFACE
    n_states = N_STATES
    #: the commands thrust, torque_body (3): output as applied after the state outputs
    N_COMMANDS = 4

    def __init__(self, params):
        # the checks, all through Params (fltrack.build.compiled records them for the C FMU)
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "limits"])
        p.positive("M", "mass", "kg")
        p.inertia("I", "inertia tensor")
        p.rotation("R0", "initial attitude", rigid_body.R0_TOLERANCE)
        p.positive("max_substep", "the substep", "s")
        actuators.check_limits(p)
        self._setup(p)

    def _setup(self, p):
        """The core's constants from the (checked) parameters p (a contract.Params).

        Traced by fltrack.build.compiled with symbols for the parameters, like the
        equations below: no value branches except through geometry.branch/select."""
        self.M = p["M"]
        self.g = p["g"]
        self._setup_state(p)
        # a condition (a Python bool for floats: the float path skips the saturation)
        self.limits = p["limits"] != 0
        self.lim = actuators.read_limits(p)

    def applied(self, u):
        """u with the thrust and torques replaced by the applied (saturated) values if
        limits; u itself otherwise."""
        if self.limits is False:
            return u
        f, tau = actuators.applied(self.limits, u[0], u[1:4], self.lim)
        return [f, *tau, *u[4:]]

    # ----------------------------------------------------------------- equations
    def _rates(self, R, V, W, u):
        """(do/dt, dV/dt, dOmega/dt) of eqs. (3)-(5)."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        v1, v2, v3 = V
        w1, w2, w3 = W
        f, t1, t2, t3, d1, d2, d3, a1, a2, a3 = u
        # (3) do/dt = R V
        od = rigid_body.world_velocity(R, V)
        # (4) dV/dt = -W x V + f/M e3 + R^T (Delta_chi - g e3)
        gz = d3 - self.g
        fm = f / self.M
        Vd = (-(w2 * v3 - w3 * v2) + r0 * d1 + r3 * d2 + r6 * gz,
              -(w3 * v1 - w1 * v3) + r1 * d1 + r4 * d2 + r7 * gz,
              -(w1 * v2 - w2 * v1) + r2 * d1 + r5 * d2 + r8 * gz + fm)
        # (5) dW/dt = I^-1 (I W x W + tau) + Delta_T
        Wd = rigid_body.euler(self.I, self.Iinv, W, (t1, t2, t3), (a1, a2, a3))
        return od, Vd, Wd
