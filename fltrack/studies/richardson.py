"""Richardson extrapolation of a co-simulation under step halving (the math only).

A fixed-step co-simulation at communication step h gives, at every time of a common grid,
o(h) = o* + C h^p + D h^(p+1) + ..., o* the h -> 0 limit (the coupled system's exact
solution).  From runs at h_0, h_1 = h_0/2, ..., h_{n-1}:

* successive differences  d_k = max over the grid of ||o(h_k) - o(h_{k+1})||
  (= C h_k^p (1 - 2^-p) to leading order);
* observed orders          p_k = log2(d_k / d_{k+1});  p = the finest one, p_{n-3};
* the asymptotic range: the finest two observed orders agree to within ``tol``
  (|p_{n-4} - p_{n-3}| <= tol, i.e. d_k / d_{k+1} is the same 2^p twice; needs n >= 4);
* the reference            o* ~ R = o_fine + (o_fine - o_coarse) / (2^p - 1), from the
  finest pair (h_{n-2}, h_{n-1}); the leading term cancels, one order higher is left: with
  the exact p, R - o* = -D h_{n-2}^(p+1) / (2 (2^p - 1)); with the fitted p (off by O(h))
  a term (o_fine - o_coarse) * O(h) of the same order adds to it;
* its error estimate       max ||R' - R||, R' the same extrapolation one level coarser
  (h_{n-3}, h_{n-2}) with the same p.  If R(h) - o* = E h^(p+1), R' - R = E h_{n-2}^(p+1)
  (2^(p+1) - 1): the estimate exceeds the error by 2^(p+1) - 1 (3 for p = 1).  It is not
  divided by that factor on purpose: the part of the error that comes from the fitted p
  only doubles from R to R' (it is linear in o_fine - o_coarse), and the divided estimate
  missed it (0.6 times the true error on the synthetic data of fltrack/tests/
  test_richardson.py); undivided it stays above the true error there and is about 3 times
  the true error on case (iii) (docs/verification.md);
* the constant             C = d_{n-2} / (h_{n-2}^p (1 - 2^-p)) and the estimated error of
  the finest run           d_{n-2} / (2^p - 1) (= C h_{n-1}^p).

Arrays are (times, ...) of positions (e.g. positions() of fltrack.studies.convergence:
(times, vehicles, 3)); norms are over the last axis, maxima over all the others.
"""
import math

import numpy as np

#: the finest two observed orders must agree to within this (d_k/d_{k+1} within 2^+-0.1, 7 %)
ASYMPTOTIC_TOL = 0.1


def max_norm(a, b):
    """max over every axis but the last of ||a - b|| (the last axis: x, y, z)."""
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float), axis=-1).max())


def differences(solutions):
    """[d_k] = [max ||o_k - o_{k+1}||] of solutions on one grid (coarse to fine)."""
    return [max_norm(solutions[k], solutions[k + 1]) for k in range(len(solutions) - 1)]


def observed_orders(d):
    """[log2(d_k / d_{k+1})]; nan where a difference is 0 (no step dependence to fit)."""
    return [math.log2(a / b) if a > 0 and b > 0 else math.nan for a, b in zip(d, d[1:])]


def extrapolate(coarse, fine, p):
    """o_fine + (o_fine - o_coarse) / (2^p - 1): coarse at step 2h, fine at step h."""
    fine = np.asarray(fine, float)
    return fine + (fine - np.asarray(coarse, float)) / (2.0 ** p - 1.0)


def check_halving(hs, rel=1e-9):
    """ValueError unless every step is half the one before."""
    for a, b in zip(hs, hs[1:]):
        if abs(a - 2.0 * b) > rel * a:
            raise ValueError(f"steps {list(hs)} do not halve: {a:g} -> {b:g}")


def richardson(hs, solutions, tol=ASYMPTOTIC_TOL):
    """Order fit and extrapolation of solutions at the halving steps hs (coarse to fine,
    at least 3).  Returns (reference array, info dict): order p, the observed orders and
    ratios d_k/d_{k+1}, the differences, C, the estimated errors of the reference and of
    the finest run, whether the asymptotic range is reached and, if not, why."""
    hs = [float(h) for h in hs]
    if len(hs) != len(solutions):
        raise ValueError(f"{len(hs)} steps but {len(solutions)} solutions")
    if len(hs) < 3:
        raise ValueError(f"Richardson extrapolation with an order fit needs at least 3 "
                         f"halving steps, got {len(hs)}")
    check_halving(hs)
    d = differences(solutions)
    orders = observed_orders(d)
    ratios = [a / b if b > 0 else math.inf if a > 0 else math.nan for a, b in zip(d, d[1:])]
    info = {"steps": hs, "differences": d, "ratios": ratios, "orders": orders, "tol": tol}
    if d[-1] == 0.0 and d[-2] == 0.0:
        # the finest runs agree exactly: no step dependence left to extrapolate
        info.update(order=math.nan, C=0.0, error_estimate=0.0, fine_error=0.0,
                    asymptotic=True, note="the finest runs agree exactly (no dependence on h): "
                                          "the reference is the finest run")
        return np.asarray(solutions[-1], float), info
    p = orders[-1]
    if not (math.isfinite(p) and p > 0.0):
        info.update(order=p, C=math.nan, error_estimate=math.nan, fine_error=math.nan,
                    asymptotic=False,
                    note=f"the differences do not shrink under halving (d = "
                         f"{', '.join(f'{x:.3g}' for x in d)} m): no convergence order")
        return np.asarray(solutions[-1], float), info
    ref = extrapolate(solutions[-2], solutions[-1], p)
    coarser = extrapolate(solutions[-3], solutions[-2], p)
    info.update(order=p, C=d[-1] / (hs[-2] ** p * (1.0 - 2.0 ** -p)),
                error_estimate=max_norm(coarser, ref),
                fine_error=d[-1] / (2.0 ** p - 1.0))
    if len(orders) < 2:
        info.update(asymptotic=False, note="one observed order only (3 runs): the asymptotic "
                                           "range is not checked (needs 4 runs)")
    elif not abs(orders[-2] - p) <= tol:
        info.update(asymptotic=False,
                    note=f"not in the asymptotic range: the observed orders at the finest steps "
                         f"are {orders[-2]:.3f} and {p:.3f} (ratios d_k/d_k+1 = {ratios[-2]:.3g} "
                         f"and {ratios[-1]:.3g}), which differ by more than {tol:g}")
    else:
        info.update(asymptotic=True,
                    note=f"asymptotic range reached: observed orders {orders[-2]:.3f} and "
                         f"{p:.3f} (ratios {ratios[-2]:.3g} and {ratios[-1]:.3g}, within "
                         f"{tol:g} in p)")
    return ref, info
