"""Planar vehicle core (PVTOL / hovercraft): the rigid body on SE(2).  No FMI here.

The paper's eqs. (2)-(5) for d = 2.  On SO(2) the attitude is the angle theta,
R(theta) = [[cos, -sin], [sin, cos]] (body to world), Omega^ = omega [[0, -1], [1, 0]] and
the Euler equation has no gyroscopic term.  The body frame is chosen so that the one thrust
acts along body e2 (a PVTOL's "up"; a hovercraft's forward axis: rename nothing, only
read e2 as "forward").  The velocity state is the world-frame v = do/dt (the paper's
R V_A); the drag acts in the body axes.

State x (6): o (2, world), v (2, world), theta, omega.
Inputs u (5): thrust f, torque tau, Delta_chi (2, world), Delta_T.

    do/dt     = v                                                   (3)
    dv/dt     = R e2 f/M - R C R^T v - g e2 + Delta_chi              (4)
    dtheta/dt = omega                                               (2)
    domega/dt = tau / J + Delta_T                                   (5)

with C = diag(c1, c2) the linear drag per unit mass along the body axes (drag force
-M C V, V = R^T v).  (4) is R times the paper's V' = -Omega^ V + chi_u + chi_c + R^T Delta_chi
with chi_u = f e2 / M, chi_c = -g R^T e2 - C V.

With ``limits`` the actuators saturate (fltrack/actuators.py, docs/actuators.md): f and tau
above are the applied values, f clipped to [thrust_min, thrust_max], tau to +-torque_max
(held over the step, as the commands are); the applied values are outputs.

The co-simulation step is classical RK4 on (o, v, theta, omega) in ceil(h/max_substep)
substeps.  SO(2) is abelian and theta is its exponential coordinate, so RK4 on theta is
the Runge-Kutta-Munthe-Kaas method: R(theta) is a rotation at every stage (no drift to
correct, no projection).
"""
from .. import actuators, geometry
from ..contract import Params
from ..geometry import not_
from ..integrators import NONFINITE_AFTER, checked_rk4, rk4
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


class PvtolPlantCore:
    """Traceable (fltrack.build.compiled): the checks through Params, the value branches
    through geometry (not_, select in actuators), the functions through geometry.OPS (looked
    up at each call: the generator swaps it)."""
    interface = INTERFACE
    n_states = N_STATES
    #: the model error of a non-finite state after a step, a printf format of (t, h)
    #: (checked_rk4's; the compiled FMU logs the same text)
    NONFINITE_TEXT = "the vehicle state" + NONFINITE_AFTER

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "limits"])
        self.M = p.positive("M", "mass", "kg")
        self.J = p.positive("J", "moment of inertia", "kg m2")
        self.g = p["g"]
        self.c = (p["drag_body[1]"], p["drag_body[2]"])
        for i in (1, 2):
            p.check(f"drag_body[{i}]", not_(p[f"drag_body[{i}]"] >= 0.0),
                    f"drag per unit mass along body e{i} must be >= 0 1/s (a negative drag "
                    "feeds energy in), got ", show=True)
        self.max_substep = p.positive("max_substep", "the substep", "s")
        actuators.check_limits(p, torque="torque_max", torque_size=None)
        self.limits = p["limits"] != 0
        self.lim = actuators.read_limits(p, torque_size=None)
        self.x0 = [p["o0_world[1]"], p["o0_world[2]"], p["v0_world[1]"], p["v0_world[2]"],
                   p["theta0"], p["omega0"]]

    def initial_state(self):
        return list(self.x0)

    def applied(self, u):
        """u with the thrust and torque replaced by the applied (saturated) values if limits;
        u itself otherwise."""
        if self.limits is False:
            return u
        f, (tau,) = actuators.applied(self.limits, u[0], (u[1],), self.lim)
        return [f, tau, *u[2:5]]

    # ----------------------------------------------------------------- equations
    def derivatives(self, t, x, u):
        """dx/dt of (2)-(5) (model exchange, the monolithic reference, the RK4 stages)."""
        return self._rates(x, self.applied(u))

    def _rates(self, x, u):
        """dx/dt for the applied commands u."""
        _, _, v1, v2, th, w = x
        f, tau, d1, d2, a = u
        c, s = geometry.OPS.cos(th), geometry.OPS.sin(th)
        c1, c2 = self.c
        # body velocity V = R^T v and the drag R C V in world coordinates
        V1, V2 = c * v1 + s * v2, -s * v1 + c * v2
        D1, D2 = c * c1 * V1 - s * c2 * V2, s * c1 * V1 + c * c2 * V2
        fm = f / self.M
        return [v1, v2,
                -s * fm - D1 + d1,
                c * fm - D2 - self.g + d2,
                w, tau / self.J + a]

    def outputs(self, t, x, u):
        """o_world, v_world, V_body, theta, R, omega, thrust_applied, torque_applied
        (interface order)."""
        o1, o2, v1, v2, th, w = x
        c, s = geometry.OPS.cos(th), geometry.OPS.sin(th)
        return [o1, o2, v1, v2, c * v1 + s * v2, -s * v1 + c * v2, th, c, -s, s, c, w,
                *self.applied(u)[0:2]]

    # ----------------------------------------------------------------- integration
    def step(self, t, h, x, u):
        """Advance x over [t, t+h] with u held, in ceil(h/max_substep) RK4 substeps."""
        u = self.applied(u)
        return checked_rk4(lambda s, z: self._rates(z, u), t, x, h, self.max_substep,
                           "the vehicle state")

    def substep(self, t, h, x, u):
        """One classical RK4 substep over [t, t+h] (step makes ceil(h/max_substep) of them;
        the compiled FMU calls this one, traced, in a loop)."""
        u = self.applied(u)
        return rk4(lambda s, z: self._rates(z, u), t, list(x), h)
