"""Planar vehicle controller core: eqs. (21)-(24) of the paper for d = 2.  No FMI here.

The plant as the law models it (plant/pvtol/core.py with the nominal M0, J0, an isotropic
nominal drag c0 and no disturbance): with n = R e1 = (cos, sin), u = R e2 = (-sin, cos)
(the thrust axis), dn/dt = omega u, du/dt = -omega n,

    v'   = u f/M0 - c0 v - g e2                                          (4)
    y''  = v' - p2                                                       (18)
    v''  = (-n omega f + u f')/M0 - c0 v'
    y''' = v'' - p3                                                      (19)
    v''' = (-u omega^2 f - n omega' f - 2 n omega f' + u f'')/M0 - c0 v''
    y''''= v''' - p4                                                     (20)

where y = o - p and p1..p4 are the exosystem's target derivatives (gamma_V, gamma_V',
gamma_V'', gamma_V''').  (f'', omega') enter y'''' through [-n f, u] / M0 = R [-e1 f, e2] / M0,
whose determinant is f / M0^2: singular at f = 0 only (an isotropic drag adds no omega' or f''
term).  The law sets y'''' = w := -a4 y''' - a3 y'' - a2 y' - a1 y - a0 int(y) dt (24):

    Q = M0 (w + p4 + c0 v'') + u omega^2 f + 2 n omega f'
    omega' = -(n . Q) / f,    f'' = u . Q,    tau = J0 omega'           (21)-(23)

(the quadrotor's Omega'_1 = -w2/f, Omega'_2 = w1/f, f'' = w3 with one rotation axis).

Controller state x (4): f, f', int(y) dt (2).  The extended state (o, v, theta, omega, f, f')
has dimension 8 = 2 x 4, the sum of the relative degrees: the linearization is exact and
complete, there are no zero dynamics (the quadrotor's yaw has no 2D counterpart), so no
second damping law like (25) is needed.  The law divides by f: |f| < f_min, or f changing
sign within a step, is an error (the quadrotor controller's stepping and messages, inherited).

anti_windup = 1 (conditional integration with the nominal limits thrust_min, thrust_max,
torque_max; docs/actuators.md, docs/vehicles.md): the quadrotor's rule with the planar law's
sensitivities (anti_windup_rates).
"""
from .. import actuators, geometry
from ..contract import Params
from ..controller.core import ControllerCore, repeated_pole_coefficients
from ..geometry import select
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


class PvtolControllerCore(ControllerCore):
    """The planar law.  The co-simulation step (RK4 substeps with the inputs held, the checks
    that f does not reach or cross 0, the halving on a stage overshoot), the check |f| >= f_min
    and the check of given coefficients (Routh) are the quadrotor controller's, inherited:
    same state layout (x[0] = f, x[1] = f'), same singularity."""
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "anti_windup"])
        self.M0 = p.positive("M0", "nominal mass", "kg")
        self.J0 = p.positive("J0", "nominal moment of inertia", "kg m2")
        p.check("drag0", geometry.not_(p["drag0"] >= 0.0),
                "nominal drag per unit mass must be >= 0 1/s, got ", show=True)
        self.a = p.choose("use_coefficients", lambda: self._given_coefficients(p),
                          lambda: repeated_pole_coefficients(
                              p.positive("pole", "the repeated pole", "1/s", " (stable)")))
        self.f_min = p.positive("f_min", "the thrust threshold", "N")
        p.abs_at_least("f0", self.f_min, "f_min", "initial thrust", "N",
                       ": the law is singular at f = 0")
        self.max_substep = p.positive("max_substep", "the substep", "s")
        actuators.check_anti_windup(p)
        actuators.check_limits(p, torque="torque_max", torque_size=None)
        p.check("thrust_min", geometry.all_([p["anti_windup"] == 1,
                                             geometry.not_(p["thrust_min"] >= p["f_min"])]),
                "with anti-windup the law holds f in [thrust_min, thrust_max] and is singular "
                "at f = 0: thrust_min must be >= f_min, got ", True)
        self.aw = p["anti_windup"] == 1
        self.lim = actuators.read_limits(p, torque_size=None)
        self.g = p["g"]
        self.c0 = p["drag0"]
        self.x0 = [p["f0"], p["f0_rate"], p["yI0[1]"], p["yI0[2]"]]

    def initial_state(self):
        return list(self.x0)

    def _derivs(self, x, u):
        """(y, y', y'', y''', v'', n, u_thrust) of the nominal model (module docstring)."""
        f, fd = x[0], x[1]
        (o1, o2, r11, r12, r21, r22, v1, v2, w,
         p01, p02, p11, p12, p21, p22, p31, p32) = u[0:17]
        M0, c0 = self.M0, self.c0
        fm, fdm = f / M0, fd / M0
        # v' = u f/M0 - c0 v - g e2, with u = R e2 = (r12, r22)
        a1, a2 = r12 * fm - c0 * v1, r22 * fm - c0 * v2 - self.g
        # v'' = (-n omega f + u f')/M0 - c0 v', with n = R e1 = (r11, r21)
        j1 = -r11 * w * fm + r12 * fdm - c0 * a1
        j2 = -r21 * w * fm + r22 * fdm - c0 * a2
        return ((o1 - p01, o2 - p02), (v1 - p11, v2 - p12), (a1 - p21, a2 - p22),
                (j1 - p31, j2 - p32), (j1, j2), (r11, r21), (r12, r22))

    def linearizing(self, t, x, u):
        """(f'', omega', y) of (21)-(24) for controller state x and inputs u."""
        f, fd, i1, i2 = x
        self.check_thrust(f, t)     # the law divides by f (the quadrotor's check)
        y, yd, ydd, yddd, vdd, n, ut = self._derivs(x, u)
        w = u[8]
        a0, a1, a2, a3, a4 = self.a
        M0, c0 = self.M0, self.c0
        # (24): the desired y'''', then Q = M0 (w + p4 + c0 v'') + u omega^2 f + 2 n omega f'
        q = [M0 * (-a4 * yddd[i] - a3 * ydd[i] - a2 * yd[i] - a1 * y[i] - a0 * x[2 + i]
                   + u[17 + i] + c0 * vdd[i]) + ut[i] * w * w * f + 2.0 * n[i] * w * fd
             for i in (0, 1)]
        # (21)-(23): -n f omega' + u f'' = Q
        return ut[0] * q[0] + ut[1] * q[1], -(n[0] * q[0] + n[1] * q[1]) / f, y

    def law(self, t, x, u):
        """(f'', tau, y) for controller state x and inputs u: tau = J0 omega'."""
        fdd, wd, y = self.linearizing(t, x, u)
        return fdd, self.J0 * wd, y

    def derivatives(self, t, x, u):
        if self.aw is True:
            return self.anti_windup_rates(t, x, u)
        fdd, _, y = self.linearizing(t, x, u)
        plain = [x[1], fdd, y[0], y[1]]
        if self.aw is False:
            return plain
        # traced (anti_windup a symbol): both, chosen per component
        return [select(self.aw, a, b) for a, b in zip(self.anti_windup_rates(t, x, u), plain)]

    def anti_windup_rates(self, t, x, u):
        """dx/dt with conditional integration (anti_windup = 1, docs/actuators.md): the
        thrust chain held in [thrust_min, thrust_max] (actuators.clamped_chain), int(y)
        frozen while the thrust or the torque is at its nominal limit and the integrator's
        own contribution to it points further out (actuators.pushes_out).  That
        contribution: d int(y)/dt = y changes Q by -M0 a0 y, hence f'' by u . dQ and omega'
        by -(n . dQ)/f, tau by J0 times that."""
        lo, hi, (tmax,) = self.lim
        # (select: traced, both branches run, and the thrust floor guard of this one must
        # then see the plain branch's f when anti_windup is 0, as the quadrotor's)
        f, fd = select(self.aw, actuators.saturate(x[0], lo, hi), x[0]), x[1]
        fdd, wd, y = self.linearizing(t, (f, fd, x[2], x[3]), u)
        df, dfd = actuators.clamped_chain(x[0], fd, fdd, lo, hi, self.a[4])
        r11, r12, r21, r22 = u[2:6]
        s = -self.M0 * self.a[0]
        dq1, dq2 = s * y[0], s * y[1]
        dfdd = r12 * dq1 + r22 * dq2
        dtau = -self.J0 * (r11 * dq1 + r21 * dq2) / f
        freeze = geometry.any_([actuators.pushes_out(f, dfdd, lo, hi),
                                actuators.pushes_out(self.J0 * wd, dtau, -tmax, tmax)])
        return [df, dfd, select(freeze, 0.0, y[0]), select(freeze, 0.0, y[1])]

    def outputs(self, t, x, u):
        """thrust, torque, thrust_rate, y (2), yI (2) (interface order)."""
        _, tau, y = self.law(t, x, u)
        return [x[0], tau, x[1], y[0], y[1], x[2], x[3]]

    def _rk4_plain(self, s, dt, x, u):
        """One classical RK4 substep from s without anti-windup (the inherited _rk4 chooses
        it or the anti-windup substep): (the new state, the thrust of stages 2-4); y, hence
        d int(y)/dt, is constant while the inputs are held."""
        half = 0.5 * dt
        lin = self.linearizing
        f, fd, i1, i2 = x
        a1, _, (y1, y2) = lin(s, x, u)
        j1, j2 = i1 + half * y1, i2 + half * y2
        f2, fd2 = f + half * fd, fd + half * a1
        a2 = lin(s + half, (f2, fd2, j1, j2), u)[0]
        f3, fd3 = f + half * fd2, fd + half * a2
        a3 = lin(s + half, (f3, fd3, j1, j2), u)[0]
        f4, fd4 = f + dt * fd3, fd + dt * a3
        a4 = lin(s + dt, (f4, fd4, i1 + dt * y1, i2 + dt * y2), u)[0]
        sixth = dt / 6.0
        return [f + sixth * (fd + 2.0 * (fd2 + fd3) + fd4),
                fd + sixth * (a1 + 2.0 * (a2 + a3) + a4),
                i1 + dt * y1, i2 + dt * y2], (f2, f3, f4)

    def output_derivatives(self, t, x, u):
        """Nominal-model y, y', y'', y''' (each a 2-tuple), for tests and diagnostics."""
        return self._derivs(x, u)[0:4]
