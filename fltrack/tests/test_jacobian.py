"""The chain-rule assembly of the coupled system's Jacobian (fltrack/master/jacobian.py)
against central differences of the whole coupled right-hand side, on small made-up
systems: feedthrough in feedthrough order, a late link, a unit conversion, an algebraic
loop (implicit function theorem), and a singular loop that must be refused."""
import numpy as np
import pytest

from fltrack.master.errors import MasterError
from fltrack.master.exchange import ExchangePlan, LoopOptions
from fltrack.master.jacobian import (Partials, assemble, central_differences, central_step,
                                     check_jacobian)
from fltrack.master.units import Conversion
from fltrack.master.wiring import Coupling, Link


class Fake:
    """A component dx/dt = f(t, x, u), y = g(t, x, u) from plain functions."""

    def __init__(self, nx, nu, f, g):
        self.nx, self.nu, self.f, self.g = nx, nu, f, g

    def partials(self, t, x, u):
        """Central differences of this component alone (what the master does for a
        component without directional derivatives)."""
        def both(x, u):
            return np.concatenate([self.f(t, x, u), self.g(t, x, u)])
        ny = len(self.g(t, x, u))
        cols = np.zeros((self.nx + ny, self.nx + self.nu))
        for j in range(self.nx + self.nu):
            z = np.concatenate([x, u])
            h = central_step(z[j])
            zp, zm = z.copy(), z.copy()
            zp[j] += h
            zm[j] -= h
            cols[:, j] = (both(zp[:self.nx], zp[self.nx:]) - both(zm[:self.nx], zm[self.nx:])) / (2 * h)
        nx = self.nx
        return Partials(cols[:nx, :nx], cols[:nx, nx:], cols[nx:, :nx], cols[nx:, nx:])


def system(comps, links, outputs, loops=(), loop_options=None):
    """(plan, rhs(t, X), partials(t, X)) of named Fake components in feedthrough order;
    links: (dst, dst input name, src, src output name, factor)."""
    order = list(comps)
    ins = {n: [] for n in order}
    for dst, dv, src, sv, fac in links:
        ins[dst].append(Link(dst, dv, src, sv, "test",
                             None if fac == 1.0 else Conversion(fac, 0.5)))
    cp = Coupling(order, ins, {n: list(outputs[n]) for n in order}, [], {}, [list(l) for l in loops])
    plan = ExchangePlan(cp, loop_options)
    sizes = [comps[n].nx for n in order]
    cuts = np.cumsum([0] + sizes)

    def evaluate(t, X):
        xs = [X[cuts[i]:cuts[i + 1]] for i in range(len(order))]
        us = [[0.0] * comps[n].nu for n in order]
        ys = plan.resolve(us, lambda i: list(comps[order[i]].g(t, xs[i], np.array(us[i]))),
                          lambda i: None, t=t)
        return xs, us, ys

    def rhs(t, X):
        xs, us, _ = evaluate(t, X)
        return np.concatenate([comps[n].f(t, x, np.array(u)) for n, x, u in zip(order, xs, us)])

    def partials(t, X):
        xs, us, _ = evaluate(t, X)
        return [comps[n].partials(t, x, np.array(u)) for n, x, u in zip(order, xs, us)]

    return plan, rhs, partials


def chain():
    """a (2 states) -> b (1 state, feedthrough) -> c (2 states), c -> a late (no feedthrough
    in a), a unit conversion on b -> c."""
    a = Fake(2, 1, lambda t, x, u: np.array([x[1], -np.sin(x[0]) + u[0] * x[1]]),
             lambda t, x, u: np.array([x[0] ** 2, np.cos(x[1])]))
    b = Fake(1, 2, lambda t, x, u: np.array([-x[0] + u[0] * u[1]]),
             lambda t, x, u: np.array([x[0] * u[0] + np.exp(0.1 * u[1])]))
    c = Fake(2, 1, lambda t, x, u: np.array([x[1] * u[0], -x[0] + t]),
             lambda t, x, u: np.array([x[0] + 2 * x[1]]))
    comps = {"a": a, "b": b, "c": c}
    links = [("b", "u1", "a", "y1", 1.0), ("b", "u2", "a", "y2", 1.0),
             ("c", "u", "b", "y", 1000.0), ("a", "u", "c", "y", 1.0)]
    return comps, links, {"a": ["y1", "y2"], "b": ["y"], "c": ["y"]}


def test_chain_rule_matches_finite_differences_of_the_coupled_rhs():
    plan, rhs, partials = system(*chain())
    assert not plan.loops and plan.late[0]        # c -> a is a late link
    rng = np.random.default_rng(1)
    for _ in range(5):
        X, t = rng.normal(size=5), float(rng.uniform(0, 3))
        J = assemble(plan, partials(t, X), t)
        Jfd = central_differences(rhs, t, X)
        assert np.abs(J - Jfd).max() <= 1e-7 * max(1.0, np.abs(Jfd).max()), (J, Jfd)
        # the coupling matters: not just the block diagonal
        assert np.abs(J[2:3, 0:2]).max() > 1e-3 and np.abs(J[3:5, 2:3]).max() > 1e-3


def test_algebraic_loop_by_the_implicit_function_theorem():
    """a and b feed each other through (y_a = x_a + u_a / 3, y_b = sin(u_b) / 2 + x_b): the
    loop u = g(u) solved at each evaluation; dF/dX through (I - C G_u)^-1."""
    a = Fake(1, 1, lambda t, x, u: np.array([-x[0] + u[0] ** 2]),
             lambda t, x, u: np.array([x[0] + u[0] / 3.0]))
    b = Fake(1, 1, lambda t, x, u: np.array([u[0] * x[0]]),
             lambda t, x, u: np.array([0.5 * np.sin(u[0]) + x[0]]))
    comps = {"a": a, "b": b}
    links = [("a", "u", "b", "y", 1.0), ("b", "u", "a", "y", 2.0)]
    plan, rhs, partials = system(comps, links, {"a": ["y"], "b": ["y"]}, loops=[("a", "b")],
                                 loop_options=LoopOptions("newton", 1e-15, 50))
    assert plan.loops
    X, t = np.array([0.3, -0.7]), 0.0
    J = assemble(plan, partials(t, X), t)
    Jfd = central_differences(rhs, t, X)
    assert np.abs(J - Jfd).max() <= 1e-7, (J, Jfd)
    assert abs(J[0, 1]) > 1e-2          # through the loop


def test_singular_loop_is_refused_naming_it():
    """y_a = u_a, y_b = u_b, a <- b <- a: I - C G_u = [[1, -1], [-1, 1]] is singular."""
    ident = Fake(1, 1, lambda t, x, u: np.array([-x[0]]), lambda t, x, u: np.array([u[0]]))
    comps = {"a": ident, "b": ident}
    links = [("a", "u", "b", "y", 1.0), ("b", "u", "a", "y", 1.0)]
    plan, _, _ = system(comps, links, {"a": ["y"], "b": ["y"]}, loops=[("a", "b")])
    parts = [Partials(np.array([[-1.0]]), np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))] * 2
    with pytest.raises(MasterError, match=r"algebraic loop\(s\) \{a, b\} is singular"):
        assemble(plan, parts, 1.5)


def test_jacobian_choices_are_checked():
    assert check_jacobian("auto", "Radau") == "fmu"
    assert check_jacobian("auto", "DOP853") is None
    assert check_jacobian("fd", "BDF") == "fd"
    with pytest.raises(MasterError, match="needs an implicit method"):
        check_jacobian("fmu", "RK45")
    with pytest.raises(MasterError, match="unknown jacobian 'exact'"):
        check_jacobian("exact", "Radau")


def test_monolithic_cores_jacobian_and_radau():
    """The monolithic solution's chain-rule Jacobian (each core by forward differences) of
    case (iii) at t = 1 s against central differences of the whole coupled right-hand side
    (forward differences: error ~ u^(1/2) relative, bound 1e-5 of max |J|), and Radau with
    it against DOP853 over the first 0.2 s of the flip (positions within 1e-5 m: both at
    rtol 1e-9)."""
    from scipy.integrate import solve_ivp

    from fltrack.master.monolithic import CoupledCores, monolithic_solution
    from fltrack.studies.convergence import POSITION
    from fltrack.studies.scenario import load_scenario
    sc = load_scenario("case_iii")
    cc = CoupledCores(sc.system, sc.parameter_sets())
    X = solve_ivp(cc.rhs, (0.0, 1.0), cc.x0, rtol=1e-9, atol=1e-9).y[:, -1]
    J = cc.jacobian(1.0, X)
    Jfd = central_differences(lambda t, x: np.asarray(cc.rhs(t, x)), 1.0, X)
    assert np.abs(J - Jfd).max() <= 1e-5 * np.abs(Jfd).max()
    grid = np.linspace(0.0, 0.2, 5)
    a = monolithic_solution(sc.system, sc.parameter_sets(), POSITION, 0.0, 0.2, grid, 1e-9, 1e-9)
    b = monolithic_solution(sc.system, sc.parameter_sets(), POSITION, 0.0, 0.2, grid, 1e-9, 1e-9,
                            method="Radau")
    assert np.abs(a.values - b.values).max() < 1e-5
