"""The Richardson reference's math (fltrack.studies.richardson) on synthetic solutions with a
known expansion o(h)(t) = o*(t) + C(t) h^p + D(t) h^(p+1), and its report text.

What the formulas must give (derived in the module's docstring):
* D = 0: d_k = max_t ||C(t)|| h_k^p (1 - 2^-p), so the fitted order is p and the constant
  max ||C|| exactly, and the extrapolation is exact (the leading term cancels);
* the extrapolation with the exact p leaves R - o* = -D h^(p+1) / (2 (2^p - 1)) pointwise,
  h the coarse step of the pair;
* with the fitted p and D != 0 the error of R is O(h^(p+1)) (halving every step divides it
  by 2^(p+1)) and the estimate max ||R' - R|| lies above it, by at most 2^(p+1) - 1.
A wrong denominator (2^p instead of 2^p - 1), the wrong pair, or a wrong order fails these
tests; p = 2 and 1.5 are tested too, so that 2^p - 1 = 1 (p = 1) hides nothing."""
import math

import numpy as np
import pytest

from fltrack.studies import richardson as rich
from fltrack.studies.convergence import (common_interval, error_summary, markdown,
                                         richardson_steps)

T = np.linspace(0.0, 10.0, 101)


def fields(vehicles=2):
    """o*(t), C(t), D(t) as (times, vehicles, 3) arrays: smooth and different per vehicle."""
    v = np.arange(1, vehicles + 1)[None, :, None]
    t = T[:, None, None]
    comp = np.arange(3)[None, None, :]
    o_star = 50.0 * np.sin(0.3 * t + comp + v)
    C = 2.0 * np.cos(0.7 * t + comp * v) + 0.5 * v
    D = 30.0 * np.sin(1.3 * t - comp) * v
    return o_star, C, D


def solutions(hs, p, D_scale=1.0, vehicles=2):
    o_star, C, D = fields(vehicles)
    return o_star, C, D, [o_star + C * h ** p + D_scale * D * h ** (p + 1) for h in hs]


HS = [0.01, 0.005, 0.0025, 0.00125]


@pytest.mark.parametrize("p", [1.0, 2.0, 1.5])
def test_a_pure_power_law_is_recovered_exactly(p):
    o_star, C, _, sols = solutions(HS, p, D_scale=0.0)
    ref, info = rich.richardson(HS, sols)
    c_max = float(np.linalg.norm(C, axis=-1).max())
    assert info["order"] == pytest.approx(p, abs=1e-9)
    assert all(o == pytest.approx(p, abs=1e-9) for o in info["orders"])
    # (rounding: the differences are 1e-4 .. 1e-6 m of positions of 50 m)
    assert info["C"] == pytest.approx(c_max, rel=1e-7)
    # the finest run's error is C h_fine^p, and its estimate says so
    assert info["fine_error"] == pytest.approx(c_max * HS[-1] ** p, rel=1e-7)
    assert rich.max_norm(sols[-1], o_star) == pytest.approx(info["fine_error"], rel=1e-7)
    # the extrapolation is exact up to rounding (errors of ~1e-4 m cancel to ~1e-13 m)
    assert rich.max_norm(ref, o_star) < 1e-11
    assert info["error_estimate"] < 1e-11
    assert info["asymptotic"] and "asymptotic range reached" in info["note"]


@pytest.mark.parametrize("p", [1.0, 2.0, 1.5])
def test_with_the_exact_order_the_next_term_is_what_is_left(p):
    o_star, _, D, sols = solutions(HS, p)
    for k in range(3):
        ref = rich.extrapolate(sols[k], sols[k + 1], p)
        expected = -D * HS[k] ** (p + 1) / (2 * (2 ** p - 1))
        assert np.allclose(ref - o_star, expected, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_with_the_fitted_order_the_error_is_one_order_higher_and_estimated_from_above(p):
    """Measured (|D/C| ~ 25 1/s): p = 1, the error 4.7e-4, 1.2e-4, 2.9e-5 m as every step is
    halved twice (ratios 3.95, 4.12; bound [3.2, 5]), the estimate 1.87 to 1.97 times it
    (bound [1, 3]), the error 11 % to 2.8 % of the finest run's; p = 2: ratios 8.08, 8.22,
    estimate 5.0 to 5.2 times the error (bound [1, 7])."""
    errors = []
    for scale in (1.0, 0.5, 0.25):
        hs = [h * scale for h in HS]
        o_star, _, _, sols = solutions(hs, p)
        ref, info = rich.richardson(hs, sols)
        err = rich.max_norm(ref, o_star)
        errors.append(err)
        assert err <= info["error_estimate"] <= (2 ** (p + 1) - 1) * err, (scale, err, info)
        assert err < 0.15 * rich.max_norm(sols[-1], o_star)   # far better than the finest run
        assert info["order"] == pytest.approx(p, abs=0.06)
    for a, b in zip(errors, errors[1:]):
        assert 0.8 * 2 ** (p + 1) <= a / b <= 1.25 * 2 ** (p + 1), errors


def test_the_fitted_order_comes_from_the_finest_pair():
    _, _, _, sols = solutions(HS, 1.0, D_scale=20.0)
    info = rich.richardson(HS, sols)[1]
    d = info["differences"]
    assert info["order"] == pytest.approx(math.log2(d[-2] / d[-1]), abs=1e-12)
    assert info["ratios"] == pytest.approx([d[0] / d[1], d[1] / d[2]])
    assert len(info["orders"]) == 2 and info["orders"][0] != info["orders"][1]


def test_outside_the_asymptotic_range_it_says_so():
    """Steps where the h^2 term is as large as the h term (|D/C| h ~ 1): the observed orders
    drift between 2 and 1 (measured 1.69, 1.51) and differ by more than the tolerance; at
    HS (above) they agree."""
    hs = [0.08, 0.04, 0.02, 0.01]
    _, _, _, sols = solutions(hs, 1.0, D_scale=1.0)
    info = rich.richardson(hs, sols)[1]
    assert abs(info["orders"][0] - info["orders"][1]) > rich.ASYMPTOTIC_TOL, info["orders"]
    assert not info["asymptotic"]
    assert "not in the asymptotic range" in info["note"]


def test_three_runs_fit_the_order_but_cannot_check_the_range():
    o_star, _, _, sols = solutions(HS[:3], 1.0, D_scale=0.0)
    ref, info = rich.richardson(HS[:3], sols)
    assert info["order"] == pytest.approx(1.0, abs=1e-9)
    assert rich.max_norm(ref, o_star) < 1e-11
    assert not info["asymptotic"] and "not checked" in info["note"]


def test_no_step_dependence():
    o_star = fields()[0]
    ref, info = rich.richardson(HS, [o_star] * 4)
    assert np.array_equal(ref, o_star) and info["asymptotic"] and info["error_estimate"] == 0.0
    assert "agree exactly" in info["note"]


def test_differences_that_grow_are_no_convergence():
    o_star, C, _, _ = solutions(HS, 1.0)
    sols = [o_star + C / h for h in HS]     # worse as h shrinks
    info = rich.richardson(HS, sols)[1]
    assert info["order"] < 0 and not info["asymptotic"]
    assert "do not shrink" in info["note"]


def test_bad_input():
    sols = solutions(HS, 1.0)[3]
    with pytest.raises(ValueError, match="at least 3"):
        rich.richardson(HS[:2], sols[:2])
    with pytest.raises(ValueError, match="do not halve"):
        rich.richardson([0.01, 0.005, 0.002], sols[:3])
    with pytest.raises(ValueError, match="3 steps but 2"):
        rich.richardson(HS[:3], sols[:2])


def test_extrapolate_and_norms():
    coarse, fine = np.array([[3.0, 0.0, 0.0]]), np.array([[2.0, 0.0, 0.0]])
    assert rich.extrapolate(coarse, fine, 1.0).tolist() == [[1.0, 0.0, 0.0]]
    assert rich.extrapolate(coarse, fine, 2.0).tolist() == [[2.0 - 1.0 / 3.0, 0.0, 0.0]]
    assert rich.max_norm([[[0, 3, 4]], [[0, 0, 1]]], np.zeros((2, 1, 3))) == 5.0


def test_the_grid_holds_every_halving():
    steps = richardson_steps(0.01)
    assert steps[:4] == [0.01, 0.005, 0.0025, 0.00125] and len(steps) == 7
    g = common_interval([0.001, 0.002, 0.005, 0.01, 0.02] + steps)
    assert g == pytest.approx(0.1)
    assert all(abs(g / h - round(g / h)) < 1e-9 for h in steps)


def test_error_summary_keeps_the_fmus_own_message():
    from fltrack.master import MasterError
    err = MasterError("component 'controller' (controller.fmu): fmi2DoStep returned discard at "
                      "t = 0.48 s\n  FMU log:\n    [error] fltrack_controller: thrust f crossed "
                      "zero")
    assert error_summary(err) == ("component 'controller' (controller.fmu): fmi2DoStep returned "
                                  "discard at t = 0.48 s: [error] fltrack_controller: thrust f "
                                  "crossed zero")
    assert error_summary(MasterError("one line")) == "one line"


def _richardson_report(status="ok"):
    o_star, _, _, sols = solutions(HS, 1.0, D_scale=0.1)
    _, fit = rich.richardson(HS, sols)
    ref = {"kind": "richardson", "label": "Richardson", "algorithm": "gauss-seidel",
           "runs": [{"h": 0.02, "stable": False, "wall_s": 0.1, "error": "thrust singular"}]
           + [{"h": h, "stable": True, "wall_s": 0.1} for h in HS],
           "used_steps": HS, "status": status, "reason": "component 'x' has no ME",
           "text": "Richardson extrapolation of the co-simulation (gauss-seidel) at h = ...",
           **fit}
    if status == "failed":
        ref.update(used_steps=[], failure="only 2 stable run(s) of the 3 tried")
    return {"scenario": "s", "vehicles": ["plant"], "grid_dt": 0.1, "reference": ref,
            "table": {"gauss-seidel": [{"h": 0.01, "stable": True, "max_dev_o": 0.02,
                                        "dev_over_h": 2.0}]} if status != "failed" else {},
            "fits": {"gauss-seidel": {"order": 1.0, "C_fit": 2.0, "C_max": 2.0,
                                      "fit_max_h": 0.01}} if status != "failed" else {},
            "limits": {}}


def test_the_convergence_report_names_its_reference():
    md = markdown(_richardson_report())
    assert "Reference: **Richardson extrapolation of the co-simulation" in md
    assert "because component 'x' has no ME" in md
    assert "| 0.02 | **no**: thrust singular |" in md
    assert "asymptotic range reached" in md and "o_A(Richardson)" in md
    failed = markdown(_richardson_report("failed"))
    assert "**No reference**: only 2 stable run(s)" in failed and "| algorithm |" not in failed
