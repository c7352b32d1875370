"""The Jacobian dF/dX of the coupled ODE, by the chain rule through the connections.

The coupled model-exchange system stacks every component's states: X = (x_1, ..., x_n),
and at every right-hand side the connections are resolved (:mod:`fltrack.master.exchange`):

    dx_i/dt = f_i(t, x_i, u_i),   y_i = g_i(t, x_i, u_i),   u = C y + c

with C the links (a source output to a destination input, times the unit conversion's
factor; the offset c does not enter a derivative).  Differentiating:

    du/dX = C (G_x + G_u du/dX)   =>   (I - C G_u) du/dX = C G_x
    dF/dX = F_x + F_u du/dX

where F_x, F_u, G_x, G_u are block diagonal with each component's partial derivatives
df_i/dx_i, df_i/du_i, dg_i/dx_i, dg_i/du_i (:class:`Partials`).  In feedthrough order
(``wiring.feedthrough_order``) C G_u is strictly block lower triangular -- an input is driven
by an earlier component, or its destination's outputs do not depend on it -- so I - C G_u is
unit lower triangular and always invertible: du/dX is forward substitution in that order.
An algebraic loop puts a diagonal block there: by the implicit function theorem the loop's
inputs are a differentiable function of X where I - C G_u of the loop is invertible (the
same condition under which the exchange step's Newton iteration converges locally); where
it is singular, the Jacobian is refused naming the loop.

Each component's partial derivatives come from ``fmi2GetDirectionalDerivative`` /
``fmi3GetDirectionalDerivative`` where its model description says
``providesDirectionalDerivative(s)``, otherwise from differences of that component alone
(its states and its inputs perturbed one at a time: forward differences, :func:`forward_step`,
for the solvers' Jacobians, which only steer Newton's iteration; central ones,
:func:`central_step`, for ``fltrack linearize``), see ``MeInstance.partials`` in
:mod:`fltrack.master.model_exchange`.
"""
from dataclasses import dataclass

import numpy as np

from .errors import MasterError

#: how the coupled ME master gets the Jacobian for an implicit solver (fltrack.master.solvers:
#: the command line's parser reads them without numpy)
from .solvers import JACOBIANS  # noqa: F401
#: the scipy solvers that use a Jacobian
IMPLICIT = ("Radau", "BDF", "LSODA")
#: the relative step of the central differences: u^(1/3), which balances the truncation
#: error h^2 |f'''| / 6 against the rounding error u |f| / h (u = 2.2e-16): both ~ u^(2/3)
CENTRAL_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)


#: the relative step of forward differences (the solvers' Jacobians): u^(1/2), error ~ u^(1/2)
FORWARD_STEP = float(np.finfo(float).eps) ** 0.5


def central_step(v):
    """The step of the central difference in a variable of value v."""
    return CENTRAL_STEP * max(1.0, abs(v))


def forward_step(v):
    """The step of the forward difference in a variable of value v."""
    return FORWARD_STEP * max(1.0, abs(v))


def central_differences(fun, t, X):
    """dfun/dX at (t, X) by central differences, column by column (central_step): the
    check of the chain rule on a whole coupled right-hand side."""
    X = np.asarray(X, float)
    n = len(X)
    J = np.empty((n, n))
    for j in range(n):
        h = central_step(X[j])
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (np.asarray(fun(t, X + e)) - np.asarray(fun(t, X - e))) / (2.0 * h)
    return J


def check_jacobian(jacobian, method):
    """The Jacobian mode used with this scipy method: None for an explicit method (which
    has no use for one), "fmu", "component-fd" or "fd"; MasterError for a bad choice."""
    if jacobian not in JACOBIANS:
        raise MasterError(f"experiment: unknown jacobian {jacobian!r}; choose one of "
                          + ", ".join(JACOBIANS))
    if method not in IMPLICIT:
        if jacobian != "auto":
            raise MasterError(f"experiment: jacobian = {jacobian!r} needs an implicit method "
                              f"({', '.join(IMPLICIT)}); {method} uses no Jacobian")
        return None
    return "fmu" if jacobian == "auto" else jacobian


@dataclass
class Partials:
    """One component's partial derivatives at the current (t, x, u): fx = df/dx, fu = df/du,
    gx = dg/dx, gu = dg/du, with f the state derivatives and g its fetched outputs (in
    the order of its output buffer), u its connected inputs (in the order of its input
    buffer)."""
    fx: np.ndarray
    fu: np.ndarray
    gx: np.ndarray
    gu: np.ndarray


@dataclass
class JacobianStats:
    """Counts over a run: system Jacobians assembled, directional-derivative calls, and
    component evaluations for the blocks made by finite differences."""
    evaluations: int = 0
    directional_calls: int = 0
    fd_evaluations: int = 0

    def as_dict(self):
        return {"evaluations": self.evaluations, "directional_calls": self.directional_calls,
                "fd_evaluations": self.fd_evaluations}


def coupling_matrix(plan, n_in, n_out):
    """C: the connected inputs of all components (stacked in plan order) as a linear
    function of their fetched outputs (stacked), unit conversion factors included."""
    uoff = np.concatenate([[0], np.cumsum(n_in)]).astype(int)
    yoff = np.concatenate([[0], np.cumsum(n_out)]).astype(int)
    C = np.zeros((uoff[-1], yoff[-1]))
    for i, links in enumerate(plan.links):
        factor = {k: f for k, f, _ in plan.conversions[i]}
        for k, s, p in links:
            C[uoff[i] + k, yoff[s] + p] = factor.get(k, 1.0)
    return C


def _block_diag(blocks, rows, cols):
    out = np.zeros((sum(rows), sum(cols)))
    r = c = 0
    for b, nr, nc in zip(blocks, rows, cols):
        if nr and nc:
            out[r:r + nr, c:c + nc] = b
        r, c = r + nr, c + nc
    return out


def assemble(plan, partials, t=None):
    """dF/dX of the coupled system (module docstring) from each component's Partials, in
    plan order."""
    nx = [p.fx.shape[0] for p in partials]
    nu = [p.fu.shape[1] for p in partials]
    ny = [p.gx.shape[0] for p in partials]
    Fx = _block_diag([p.fx for p in partials], nx, nx)
    if not sum(nu):
        return Fx
    Fu = _block_diag([p.fu for p in partials], nx, nu)
    Gx = _block_diag([p.gx for p in partials], ny, nx)
    Gu = _block_diag([p.gu for p in partials], ny, nu)
    C = coupling_matrix(plan, nu, ny)
    # only the connected inputs and the outputs that drive them enter (a core's input and
    # output vectors hold many that are neither)
    rows, cols = np.flatnonzero(C.any(axis=1)), np.flatnonzero(C.any(axis=0))
    C, Gx, Fu = C[np.ix_(rows, cols)], Gx[cols], Fu[:, rows]
    Gu = Gu[np.ix_(cols, rows)]
    M = np.eye(len(rows)) - C @ Gu
    if plan.loops:
        cond = np.linalg.cond(M)
        if not cond < 1e12:
            names = "; ".join("{" + ", ".join(m) + "}" for m in plan.loop_names)
            when = "" if t is None else f" at t = {t:.6g} s"
            raise MasterError(f"the Jacobian of the coupled system cannot be formed{when}: "
                              f"I - dC/dy dg/du of the algebraic loop(s) {names} is singular "
                              f"(condition number {cond:.3g}), so the loop's inputs are not a "
                              "differentiable function of the states there (implicit function "
                              "theorem); use jacobian = 'fd' or an explicit method")
    dudX = np.linalg.solve(M, C @ Gx)
    return Fx + Fu @ dudX
