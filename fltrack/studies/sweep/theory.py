"""What the linear error dynamics predict for the sweeps' maps (docs/robustness.md).

Pure mass mismatch (docs/math.md, "Mass mismatch"): with mu = M0/M, I = I0, Delta_T = 0 and
a constant Delta_chi the output error obeys the linear, time-invariant

    y'''' + a4 y''' + a3 y'' + mu (a2 y' + a1 y + a0 int y)
        = -(1 - mu) (gamma''' + a4 gamma'' + a3 gamma' + a3 g e3) + a3 Delta_chi,

driven by the exosystem's output gamma (which does not depend on the vehicle); constants
(Delta_chi, g) only shift int y.  Once the exosystem has converged gamma = do_r/dt, so for
the reference (27) (o_r = c + r [sin wt, cos wt, cos(wt + pi/4)]) the steady state is the
frequency response at w:

    Y = s F / P_mu(s),  P_mu(s) = s^5 + a4 s^4 + a3 s^3 + mu (a2 s^2 + a1 s + a0),
    F = -(1 - mu) (s^4 + a4 s^3 + a3 s^2) O_r,   s = j w.

With (s + p)^5, a_k = C(5, k) p^(5-k).  For p >> w the denominator is mu a0 = mu p^5 and
the numerator's leading term s a3 s^2 = 10 p^2 (j w)^3, so

    |Y| -> 10 (1 - mu) / mu * w^3 |O_r| / p^3:        the bound falls as p^-3

(the mass error multiplies the feedforward of the target's acceleration, which enters
through a3 = 10 p^2; the integral gain a0 = p^5 rejects it).  At p = 4..6 and w = 1 the
local slope is steeper than -3 (:func:`local_exponent`).

Stability: P_mu(p s) / p^5 = s^5 + 5 s^4 + 10 s^3 + mu (10 s^2 + 5 s + 1) does not depend on
p, so the loop is Hurwitz for the same mass ratios at every gain: M/M0 in
:func:`stable_mass_ratios` (0.26 .. 3.8), whatever p (the linear model; the co-simulation
step and the flip add their own limits)."""
import math

import numpy as np
from scipy.optimize import brentq

from ...controller.core import repeated_pole_coefficients

#: the reference (27) of the paper's scenarios: radius [m], angular rate [rad/s]
RADIUS, OMEGA = 50.0, 1.0


def reference_amplitude(radius=RADIUS):
    """O_r of (27) written as Re(O_r e^{j w t})."""
    return radius * np.array([-1j, 1.0, np.exp(1j * math.pi / 4)])


def mass_mismatch_steady_state(t, mu, a, radius=RADIUS, w=OMEGA):
    """y(t) [m], shape (len(t), 3), of the steady state above for the coefficients a."""
    a0, a1, a2, a3, a4 = a
    s = 1j * w
    P = s ** 5 + a4 * s ** 4 + a3 * s ** 3 + mu * (a2 * s ** 2 + a1 * s + a0)
    F = -(1.0 - mu) * (s ** 4 + a4 * s ** 3 + a3 * s ** 2) * reference_amplitude(radius)
    return np.real(np.outer(np.exp(1j * w * np.asarray(t, float)), s * F / P))


def mass_mismatch_bound(pole, mass_ratio, radius=RADIUS, w=OMEGA, n=720):
    """max ||y|| [m] of the steady state for (s + pole)^5 and M/M0 = mass_ratio."""
    t = np.linspace(0.0, 2.0 * math.pi / w, n, endpoint=False)
    y = mass_mismatch_steady_state(t, 1.0 / mass_ratio, repeated_pole_coefficients(pole),
                                   radius, w)
    return float(np.linalg.norm(y, axis=1).max())


def asymptotic_bound(pole, mass_ratio, radius=RADIUS, w=OMEGA):
    """10 (1 - mu)/mu w^3 |O_r| / p^3: the bound for p >> w, |O_r| the largest ||Re(O_r e^{jwt})||."""
    mu = 1.0 / mass_ratio
    t = np.linspace(0.0, 2.0 * math.pi / w, 720, endpoint=False)
    orbit = np.linalg.norm(np.real(np.outer(np.exp(1j * w * t), reference_amplitude(radius))),
                           axis=1).max()
    return 10.0 * abs(1.0 - mu) / mu * w ** 3 * orbit / pole ** 3


def local_exponent(p_low, p_high, mass_ratio, **kw):
    """The least-squares slope of log(bound) on log(p) over a geometric grid between the
    poles: what a fit of a sweep over that range should measure."""
    p = np.geomspace(p_low, p_high, 9)
    b = [mass_mismatch_bound(x, mass_ratio, **kw) for x in p]
    return float(np.polyfit(np.log(p), np.log(b), 1)[0])


def _max_real_root(mu):
    return float(np.roots([1.0, 5.0, 10.0, 10.0 * mu, 5.0 * mu, mu]).real.max())


def growth_rate(pole, mass_ratio):
    """The largest real part of the roots of P_mu [1/s] for (s + pole)^5 and M/M0 =
    mass_ratio: negative inside the stable band, the rate e^(sigma t) at which the error's
    unstable mode grows outside it (p times that of the scaled polynomial)."""
    return pole * _max_real_root(1.0 / mass_ratio)


def stable_mass_ratios():
    """(lowest, highest) M/M0 for which P_mu is Hurwitz (any p): the roots of the largest
    real part of the scaled polynomial, bracketed and solved (scipy brentq)."""
    mu_high = brentq(_max_real_root, 1.0, 20.0, xtol=1e-12)     # light vehicle: mu > 1
    mu_low = brentq(_max_real_root, 1e-3, 1.0, xtol=1e-12)      # heavy vehicle: mu < 1
    return 1.0 / mu_high, 1.0 / mu_low
