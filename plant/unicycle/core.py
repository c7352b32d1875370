"""Unicycle plant core: a differential-drive robot with the no-slip constraint.  No FMI here.

State x (5): o (2, world), theta, v (forward speed), Omega (yaw rate).
Inputs u (5): F (forward force), tau (yaw torque), Delta_chi (2, world), Delta_T.

The body frame is (e1, e2) = (R e1, R e2) with R = R(theta) = [[c, -s], [s, c]]; the centre
of mass sits on the wheel axle.  The no-slip constraint says the velocity has no lateral
component, e2 . do/dt = 0, so do/dt = v e1 and the configuration (o, theta) in SE(2) moves
with two velocities (v, Omega).  Newton with the constraint force lambda e2 (its Lagrange
multiplier) and friction:

    M d2o/dt2 = (F - M b_v v - F_roll tanh(v / v_roll)) e1 + lambda e2 + M Delta_chi
    J dOmega/dt = tau - J b_Omega Omega + J Delta_T

Differentiating the constraint, e2 . d2o/dt2 = v Omega (since de2/dt = -Omega e1), so the e1
and e2 components give

    do/dt     = v e1
    dtheta/dt = Omega
    dv/dt     = F / M - b_v v - (F_roll / M) tanh(v / v_roll) + Delta_chi . e1
    dOmega/dt = tau / J - b_Omega Omega + Delta_T
    lambda    = M (v Omega - Delta_chi . e2)                   (the constraint force, N)

With ``limits`` the actuators saturate (fltrack/actuators.py, docs/actuators.md): F is
clipped to [force_min, force_max] and tau to [-torque_max, torque_max] before they act
(outputs force_applied, torque_applied); held over the step as the commands are.

SO(2) is abelian: integrating theta' = Omega with Runge-Kutta is the exact Lie-group step
(R = exp(theta J) never leaves SO(2)), and the velocity v e1 has no lateral component by
construction, so the constraint holds to rounding at every step.
"""
from .. import actuators, geometry
from ..contract import Params
from ..geometry import not_
from ..integrators import NONFINITE_AFTER, checked_rk4, rk4
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


def nonnegative(p, name, what, unit):
    """The value of name, which must be >= 0 (else a ParameterError naming it)."""
    p.check(name, not_(p[name] >= 0.0), f"{what} must be >= 0 {unit}, got ", show=True)
    return p[name]


class UnicyclePlantCore:
    """Traceable (fltrack.build.compiled): the checks through Params, the value branches
    through geometry (not_, select in actuators), cos, sin, tanh through geometry.OPS."""
    interface = INTERFACE
    n_states = N_STATES
    #: the model error of a non-finite state after a step, a printf format of (t, h)
    #: (checked_rk4's; the compiled FMU logs the same text)
    NONFINITE_TEXT = "the robot's state" + NONFINITE_AFTER

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "limits"])
        actuators.check_limits(p, force="force", torque_size=None)
        self.limits = p["limits"] != 0
        self.lim = actuators.read_limits(p, force="force", torque_size=None)
        self.M = p.positive("M", "mass", "kg")
        self.J = p.positive("J", "yaw inertia", "kg m2")
        self.b_v = nonnegative(p, "b_v", "viscous friction rate", "1/s")
        self.F_roll = nonnegative(p, "F_roll", "rolling resistance", "N")
        self.v_roll = p.positive("v_roll", "the rolling resistance's speed scale", "m/s")
        self.b_W = nonnegative(p, "b_Omega", "yaw friction rate", "1/s")
        self.max_substep = p.positive("max_substep", "the substep", "s")
        num = p.number  # float (symbols as they are while traced)
        self.x0 = [num(p["o0_world[1]"]), num(p["o0_world[2]"]), num(p["theta0"]),
                   num(p["v0"]), num(p["Omega0"])]

    def initial_state(self):
        return list(self.x0)

    # ----------------------------------------------------------------- equations
    def applied(self, u):
        """(F, tau) that act: the commands, saturated if limits."""
        if self.limits is False:
            return u[0], u[1]
        F, (tau,) = actuators.applied(self.limits, u[0], (u[1],), self.lim)
        return F, tau

    def derivatives(self, t, x, u):
        """dx/dt (see the module docstring)."""
        _, _, th, v, W = x
        F, tau = self.applied(u)
        d1, d2, a = u[2], u[3], u[4]
        ops = geometry.OPS
        c, s = ops.cos(th), ops.sin(th)
        vd = (F / self.M - self.b_v * v - self.F_roll / self.M * ops.tanh(v / self.v_roll)
              + d1 * c + d2 * s)
        return [v * c, v * s, W, vd, tau / self.J - self.b_W * W + a]

    def outputs(self, t, x, u):
        """o_world, theta, R, v_world, v_forward, Omega, constraint_force, force_applied,
        torque_applied (interface order)."""
        o1, o2, th, v, W = x
        d1, d2 = u[2], u[3]
        c, s = geometry.OPS.cos(th), geometry.OPS.sin(th)
        lam = self.M * (v * W - (-d1 * s + d2 * c))
        return [o1, o2, th, c, -s, s, c, v * c, v * s, v, W, lam, *self.applied(u)]

    # ----------------------------------------------------------------- integration
    def step(self, t, h, x, u):
        """Advance x over [t, t+h] with u held: classical RK4 in ceil(h/max_substep) substeps."""
        return checked_rk4(lambda s, z: self.derivatives(s, z, u), t, x, h, self.max_substep,
                           "the robot's state")

    def substep(self, t, h, x, u):
        """One classical RK4 substep over [t, t+h]."""
        return rk4(lambda s, z: self.derivatives(s, z, u), t, list(x), h)
