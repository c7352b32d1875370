"""The monolithic solution: the same model cores, coupled through the same checked wiring
as the co-simulation, integrated as one ODE by scipy (DOP853, tight tolerances).

Every right-hand-side evaluation passes outputs to inputs in feedthrough order (the
exchange step of :mod:`fltrack.master.exchange`), so the coupling is exact and the only
error left is the integrator's.  This is the truth the co-simulation is measured against
(``fltrack convergence``) and the check of the coupled model-exchange run (``fltrack verify``).
"""
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..contract import ModelError
from .errors import MasterError
from .exchange import ExchangePlan
from .instances import CoreInstance, core_for
from .jacobian import IMPLICIT, Partials, assemble, forward_step
from .interrupts import check as check_interrupt
from .model_info import model_info_from_interface
from .system import read_with_parameters
from .wiring import check_coupling


@dataclass
class MonolithicSolution:
    """The recorded variables of the monolithic ODE sampled at the requested times."""
    time: np.ndarray
    columns: list          # "component.variable"
    values: np.ndarray     # shape (len(time), len(columns))
    nfev: int
    status: str

    def column(self, name):
        return self.values[:, self.columns.index(name)]


class CoupledCores:
    """The coupled ODE of a system's cores (fltrack models only)."""

    def __init__(self, system, parameter_sets: Iterable[dict] = (), record: Iterable[str] = ()):
        system, params = read_with_parameters(system, parameter_sets)
        classes = {c.name: core_for(c.path) for c in system.components}
        infos = {n: model_info_from_interface(cls.interface) for n, cls in classes.items()}
        cp = check_coupling(system, infos, params, record)
        self.order = cp.order
        self.record = cp.record
        self.cores, self.slices, self.u0 = [], [], []
        n = 0
        for name in self.order:
            inst = CoreInstance(name, classes[name], infos[name])
            inst.set_parameters(cp.parameters.get(name, {}))
            inst.enter_init()
            self.cores.append(inst.core)
            self.slices.append(slice(n, n + inst.core.n_states))
            n += inst.core.n_states
            self.u0.append(list(inst.inputs))
        self.n = n
        self.x0 = np.concatenate([np.asarray(c.initial_state(), float) for c in self.cores])
        # the exchange step on the cores' own input and output vectors
        self.plan = ExchangePlan(cp).remapped([c.interface.inputs for c in self.cores],
                                              [c.interface.outputs for c in self.cores])
        idx = {name: i for i, name in enumerate(self.order)}
        self.rec = []
        for comp, var in self.record:
            i = idx[comp]
            iface = self.cores[i].interface
            if var in iface.outputs:
                self.rec.append((i, "y", iface.outputs.index(var)))
            elif var in iface.inputs:
                self.rec.append((i, "u", iface.inputs.index(var)))
            else:
                raise MasterError(f"record: '{comp}.{var}' is not an output or input of the core")
        self.nfev = 0
        self.njev = 0

    def evaluate(self, t, X):
        """(states, inputs, outputs) per component at (t, X), connections resolved."""
        if hasattr(X, "tolist"):
            X = X.tolist()  # Python floats: numpy scalars slow the pure-Python cores ~3x
        xs = [X[s] for s in self.slices]
        us = [list(u) for u in self.u0]
        cores = self.cores
        ys = self.plan.resolve(us, lambda i: cores[i].outputs(t, xs[i], us[i]), _nothing, t=t)
        return xs, us, ys

    def rhs(self, t, X):
        self.nfev += 1
        xs, us, _ = self.evaluate(t, X)
        out = []
        for core, x, u in zip(self.cores, xs, us):
            out += core.derivatives(t, x, u)
        return out

    def jacobian(self, t, X):
        """dF/dX at (t, X) by the chain rule through the connections (jacobian.py), each
        core's partial derivatives by its own forward differences (connected inputs only:
        the others are constants)."""
        if hasattr(X, "tolist"):
            X = X.tolist()
        xs, us, ys = self.evaluate(t, X)
        parts = []
        for i, core in enumerate(self.cores):
            x, u = list(xs[i]), list(us[i])
            nx, nu, ny = len(x), len(u), len(ys[i])
            cols = np.zeros((nx + ny, nx + nu))

            def value(x, u):
                return np.concatenate([np.asarray(core.derivatives(t, x, u), float),
                                       np.asarray(core.outputs(t, x, u), float)])

            base = value(x, u)
            for j in range(nx):
                h = forward_step(x[j])
                xp = list(x)
                xp[j] += h
                cols[:, j] = (value(xp, u) - base) / h
            for k in sorted({k for k, _, _ in self.plan.links[i]}):
                h = forward_step(u[k])
                up = list(u)
                up[k] += h
                cols[:, nx + k] = (value(x, up) - base) / h
            parts.append(Partials(cols[:nx, :nx], cols[:nx, nx:], cols[nx:, :nx], cols[nx:, nx:]))
        self.njev += 1
        return assemble(self.plan, parts, t)

    def recorded(self, t, X):
        _, us, ys = self.evaluate(t, X)
        return [ys[i][p] if kind == "y" else us[i][p] for i, kind, p in self.rec]


def monolithic_solution(system, parameter_sets: Iterable[dict], record: Iterable[str], t0: float,
                        t1: float, times, rtol: float = 1e-10, atol: float = 1e-10,
                        method: str = "DOP853", max_step: float = np.inf) -> MonolithicSolution:
    """Integrate the coupled cores from t0 to t1 and sample the recorded variables at times."""
    cc = CoupledCores(system, parameter_sets, record)

    def fun(t, X):
        check_interrupt(t, " in the monolithic reference")  # no FMU here: any call will do
        try:
            return cc.rhs(t, X)
        except ModelError as exc:
            raise MasterError(f"monolithic reference: {exc}", time=t) from None

    def jac(t, X):
        try:
            return cc.jacobian(t, X)
        except ModelError as exc:
            raise MasterError(f"monolithic reference: {exc}", time=t) from None

    # an implicit method gets the Jacobian by the chain rule through the connections (each
    # core by its own forward differences): scipy's differences of the whole right-hand side
    # grow the step of a column that changes nothing (the exosystem's constant generator
    # states) tenfold per Jacobian, unbounded, until it overflows (docs/linearize.md)
    extra = {"jac": jac} if method in IMPLICIT else {}
    sol = solve_ivp(fun, (t0, t1), cc.x0, method=method, rtol=rtol, atol=atol,
                    dense_output=True, max_step=max_step, **extra)
    if not sol.success:
        raise MasterError(f"monolithic reference failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    times = np.asarray(times, float)
    X = sol.sol(times)
    values = np.array([cc.recorded(t, X[:, k]) for k, t in enumerate(times)])
    cols = [f"{c}.{v}" for c, v in cc.record]
    return MonolithicSolution(times, cols, values, cc.nfev, sol.message)


def orthonormality_drift(values, columns, prefix="plant"):
    """max over time of |R^T R - I| for the recorded R of a component (diagnostic)."""
    R = np.stack([values[:, columns.index(f"{prefix}.R[{i},{j}]")]
                  for i in (1, 2, 3) for j in (1, 2, 3)], axis=1).reshape(-1, 3, 3)
    err = np.einsum("nki,nkj->nij", R, R) - np.eye(3)
    return float(np.abs(err).max()) if len(err) else math.nan


def _nothing(i):
    """write() of the exchange on the cores: their input vectors are the buffers."""
