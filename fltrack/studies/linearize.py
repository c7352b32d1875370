"""The closed loop linearized around its tracking solution (``fltrack linearize SCENARIO --at T``).

1. The scenario's system runs as coupled model exchange (every component's continuous
   states together; CS-only fltrack FMUs replaced by their ME twins as ``fltrack verify``
   does) from its start to T.
2. There the Jacobian J = dF/dX of the coupled ODE is formed by the chain rule through the
   connections (:mod:`fltrack.master.jacobian`): each component's exact directional
   derivatives where its FMU provides them, its own central differences where not.
3. **Geometry.**  A state group of nine entries ``NAME[i,j]`` (i, j = 1..3) whose value at T
   is a rotation (|R^T R - I| < 1e-6, det R > 0) lives on SO(3): its nine entries carry
   three directions of motion and six (the symmetric part of R^T dR) that are not motions.
   It is linearized in the tangent space, dR = R xi^ with the body-frame rotation vector xi
   (3 coordinates, named ``NAME.xi[k]``): A = P J E, E the embedding xi -> vec(R xi^), P its
   left inverse xi = vee(skew(R^T dR)).  This is exactly the Jacobian of the ODE in the
   exponential chart R = R(T) exp(xi^) at xi = 0 (docs/linearize.md).
4. **Spectrum by blocks.**  The states are split into the strongly connected components of
   "the derivative of state i depends on state j" (A_ij != 0); in their topological order A
   is block triangular, so its eigenvalues are those of the diagonal blocks, each named by
   its states.  A component whose derivatives depend on no other component's state is
   exogenous to the loop (the exosystem: the reference generator and the virtual
   structure's filter); its eigenvalues are reported as such.
5. **Pole placement.**  fltrack's controller places the output-error dynamics at the roots
   of s^5 + a4 s^4 + ... + a0, (s + p)^5 by default, once per axis (multiplicity 15), and
   its yaw-rate loop at -k_Omega / I0_33.  At an equilibrium of a nominal closed loop these
   are eigenvalues of A exactly.  A repeated root of a Jordan block of size 5 moves like
   eps^(1/5) under a relative perturbation eps of the matrix:
   |lambda + p| <= p (31 eps)^(1/5) (the coefficients' perturbation, sum_k C(5,k) = 31, see
   docs/linearize.md), with eps = 1e-13 for exact derivatives and 1e-9 for central
   differences, plus max |dX/dt| / p for the state's distance from the equilibrium.  Off an equilibrium (a moving tracking solution) the frozen Jacobian's
   eigenvalues are not the closed-loop poles, and the report says so.
"""
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..master import MasterError, MeExperiment, ModelExchange
from ..master.jacobian import JACOBIANS
from ..master.variants import me_variant

#: relative error of the Jacobian: exact directional derivatives (rounding, with margin),
#: and central differences (truncation + rounding ~ u^(2/3) = 3.7e-11, with margin for the
#: models' third derivatives)
EPS_EXACT = 1e-13
EPS_FD = 1e-9
#: tolerance of the orthonormality test of a rotation state group
ROTATION_TOL = 1e-6
_MATRIX = re.compile(r"^(.*)\[([1-3]),([1-3])\]$")


@dataclass
class Linearization:
    """The linearization at time t: A (tangent coordinates), its state names, the embedded
    Jacobian J and its names, the state X and dX/dt, the spectrum by blocks."""
    scenario: str
    t: float
    A: np.ndarray
    names: list
    J: np.ndarray
    embedded_names: list
    X: np.ndarray
    dX: np.ndarray
    rotations: list                    # [(component, group name, R)] reduced to the tangent
    blocks: list = field(default_factory=list)   # [{"states", "eigenvalues", "exogenous"}]
    exact: dict = field(default_factory=dict)    # component -> exact derivatives used
    components: dict = field(default_factory=dict)  # component -> slice in A
    poles: dict | None = None
    #: rotation groups kept as nine entries (tangent=False)
    embedded_rotations: list = field(default_factory=list)

    @property
    def eigenvalues(self):
        return np.concatenate([b["eigenvalues"] for b in self.blocks]) if self.blocks else np.zeros(0)


def rotation_groups(names, X, tol=ROTATION_TOL):
    """[(first index, group name)] of the nine-entry groups NAME[i,j] (row-major, consecutive)
    whose value is a rotation matrix."""
    out, k = [], 0
    while k + 9 <= len(names):
        m = _MATRIX.match(names[k])
        if m and m.group(2, 3) == ("1", "1"):
            base = m.group(1)
            want = [f"{base}[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
            if list(names[k:k + 9]) == want:
                R = np.asarray(X[k:k + 9], float).reshape(3, 3)
                if (np.abs(R.T @ R - np.eye(3)).max() < tol and np.linalg.det(R) > 0):
                    out.append((k, base))
                    k += 9
                    continue
        k += 1
    return out


def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def tangent_maps(names, X, groups):
    """(E, P, tangent names): E maps the tangent coordinates to the embedded states (each
    rotation group: xi -> vec(R xi^), the rest: identity), P is its left inverse
    (xi = vee(skew(R^T dR)))."""
    n = len(names)
    starts = {k: base for k, base in groups}
    cols, tnames = [], []
    k = 0
    while k < n:
        if k in starts:
            cols.append(("R", k))
            tnames += [f"{starts[k]}.xi[{i}]" for i in (1, 2, 3)]
            k += 9
        else:
            cols.append(("x", k))
            tnames.append(names[k])
            k += 1
    m = len(tnames)
    E, P = np.zeros((n, m)), np.zeros((m, n))
    c = 0
    for kind, k in cols:
        if kind == "x":
            E[k, c] = P[c, k] = 1.0
            c += 1
            continue
        R = np.asarray(X[k:k + 9], float).reshape(3, 3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1.0
            E[k:k + 9, c + i] = (R @ _hat(e)).ravel()
        for a in range(3):
            for b in range(3):
                M = np.zeros((3, 3))
                M[a, b] = 1.0
                S = R.T @ M
                K = 0.5 * (S - S.T)
                P[c:c + 3, k + 3 * a + b] = (K[2, 1], K[0, 2], K[1, 0])
        c += 3
    return E, P, tnames


def spectrum_blocks(A, names, component_of, tol=1e-13):
    """The strongly connected components of the dependency graph of A (i depends on j where
    |A_ij| > tol max|A|), in an order that makes A block triangular, each with its states and
    eigenvalues; "exogenous" marks blocks of components whose derivatives depend on no other
    component's state."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    n = A.shape[0]
    if n == 0:
        return []
    dep = np.abs(A) > tol * max(np.abs(A).max(), 1e-300)
    ncomp, label = connected_components(csr_matrix(dep), directed=True, connection="strong")
    comps = sorted(set(component_of))
    exogenous = {c: not any(dep[i, j] for i in range(n) if component_of[i] == c
                            for j in range(n) if component_of[j] != c) for c in comps}
    blocks = []
    for b in range(ncomp):
        idx = np.flatnonzero(label == b)
        ev = np.linalg.eigvals(A[np.ix_(idx, idx)])
        owners = sorted({component_of[i] for i in idx})
        blocks.append({"states": [names[i] for i in idx], "index": idx.tolist(),
                       "eigenvalues": ev, "components": owners,
                       "exogenous": all(exogenous[c] for c in owners)})
    blocks.sort(key=lambda b: (not b["exogenous"], b["components"], b["index"][0]))
    return blocks


def _param(me, comp, var):
    p = me.coupling.parameters.get(comp, {}).get(var)
    if p is not None:
        return p.value
    return me.infos[comp].variables[var].start


def expected_poles(me):
    """The controller's pole placement: {"component", "p" (None with explicit
    coefficients), "roots" (of s^5 + a4 s^4 + ... + a0), "multiplicity" (3 axes), "yaw"
    (-k_Omega / I0_33)}, or None if the system has no fltrack controller."""
    for comp, info in me.infos.items():
        if not info.model_name.startswith("fltrack_controller"):
            continue
        use = _param(me, comp, "use_coefficients")
        use = str(use).lower() in ("true", "1") if not isinstance(use, bool) else use
        if use:
            a = [float(_param(me, comp, f"a{k}")) for k in range(5)]
            p = None
        else:
            p = float(_param(me, comp, "pole"))
            a = [p ** 5, 5 * p ** 4, 10 * p ** 3, 10 * p ** 2, 5 * p]
        roots = np.roots([1.0, a[4], a[3], a[2], a[1], a[0]])
        yaw = -float(_param(me, comp, "k_Omega")) / float(_param(me, comp, "I0[3,3]"))
        return {"component": comp, "p": p, "a": a, "roots": roots, "multiplicity": 3,
                "yaw": yaw}
    return None


def pole_bound(p, eps):
    """|lambda + p| <= p (31 eps)^(1/5): a root of multiplicity 5 of the companion
    polynomial (s + p)^5 under relative coefficient errors eps (module docstring)."""
    return p * (31.0 * eps) ** 0.2


def compare_poles(lin, eps):
    """The eigenvalues of the vehicle loop (non-exogenous blocks) against the pole
    placement: {"p", "bound", "expected", "found", "max_dist", "nearest"}."""
    poles = lin.poles
    if poles is None or poles["p"] is None:
        return None
    p = poles["p"]
    loop = np.concatenate([b["eigenvalues"] for b in lin.blocks if not b["exogenous"]] or
                          [np.zeros(0)])
    expected = 3 * 5 + (1 if abs(poles["yaw"] + p) <= 1e-12 * p else 0)
    dist = np.sort(np.abs(loop + p))
    bound = pole_bound(p, eps)
    nearest = dist[:expected]
    return {"p": p, "bound": bound, "eps": eps, "expected": expected,
            "found": int((dist <= bound).sum()),
            "max_dist": float(nearest.max()) if len(nearest) else math.nan,
            "next_dist": float(dist[expected]) if len(dist) > expected else math.nan}


def linearize(scenario, at, jacobian="fmu", method="DOP853", rtol=1e-10, atol=1e-10,
              tangent=True, notes=None):
    """The Linearization of a scenario's closed loop at t = at (module docstring)."""
    if jacobian not in ("fmu", "component-fd"):
        raise MasterError(f"linearize: jacobian must be 'fmu' or 'component-fd', not "
                          f"{jacobian!r} (choices of the solvers: {', '.join(JACOBIANS)})")
    ex = scenario.experiment
    if not (isinstance(at, (int, float)) and math.isfinite(at)) or not ex.start <= at <= ex.stop:
        raise MasterError(f"--at {at!r}: outside the run of scenario '{scenario.name}' "
                          f"({ex.start:g} .. {ex.stop:g} s)")
    me = ModelExchange(me_variant(scenario.system, notes), scenario.parameter_sets(), [],
                       record_defaults=False, **scenario.master_options(model_exchange=True))
    mex = MeExperiment(ex.start, ex.stop, ex.stop - ex.start, method, rtol, atol)

    def inspect(t, X):
        J = me.jacobian(t, X, jacobian)
        dX = me.rhs(t, X)
        insts = [me.instances[c] for c in me.coupling.order]
        exact = {inst.name: jacobian == "fmu" and inst.provides_derivatives for inst in insts}
        names, owner = [], []
        for inst in insts:
            for s in inst.info.state_names:
                names.append(f"{inst.name}.{s[2:] if s.startswith('x.') else s}")
                owner.append(inst.name)
        return t, np.asarray(X, float), J, np.asarray(dX, float), names, owner, exact

    try:
        t, X, J, dX, names, owner, exact = me.state_at(mex, float(at), inspect)
    except MasterError as exc:
        raise MasterError(f"scenario '{scenario.name}': the run stopped before t = {at:g} s: "
                          f"{exc}", component=exc.component, variable=exc.variable,
                          time=exc.time, log=exc.log) from None
    if len(names) != len(X):
        raise MasterError(f"scenario '{scenario.name}': the model descriptions name "
                          f"{len(names)} states but the FMUs have {len(X)}")
    found = rotation_groups(names, X)
    groups = found if tangent else []
    E, P, tnames = tangent_maps(names, X, groups)
    A = P @ J @ E
    towner = [owner[int(np.flatnonzero(E[:, c])[0])] for c in range(E.shape[1])]
    comps, start = {}, 0
    for c in me.coupling.order:
        n = towner.count(c)
        comps[c] = slice(start, start + n)
        start += n
    lin = Linearization(scenario.name, t, A, tnames, J, names, X, P @ dX,
                        [(owner[k], base, X[k:k + 9].reshape(3, 3)) for k, base in groups],
                        spectrum_blocks(A, tnames, towner), exact, comps, expected_poles(me))
    lin.embedded_rotations = [base for _, base in found] if not tangent else []
    return lin


def eps_of(lin):
    """The relative perturbation of the vehicle loop's Jacobian against the one at the
    equilibrium: the Jacobian's own error (EPS_EXACT with exact derivatives for every loop
    component, EPS_FD with central differences) plus the distance of the state from the
    equilibrium, max |dX/dt| / p (the loop's modes decay at p, so the state is that far
    from where dX/dt = 0; docs/linearize.md)."""
    loop = {c for b in lin.blocks if not b["exogenous"] for c in b["components"]}
    eps = EPS_EXACT if loop and all(lin.exact.get(c) for c in loop) else EPS_FD
    p = (lin.poles or {}).get("p") or 1.0
    return eps + (float(np.abs(lin.dX).max()) if len(lin.dX) else 0.0) / p


def _fmt(z):
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.6g}j"


def _states_text(states):
    """States compressed: 'oV_world[1..3]'-style runs are not merged; the list is cut."""
    return ", ".join(states) if len(states) <= 6 else ", ".join(states[:5]) + f", ... ({len(states)})"


def report_lines(lin, full_matrix=False):
    """The text `fltrack linearize` prints."""
    eq = float(np.abs(lin.dX).max()) if len(lin.dX) else 0.0
    lines = [f"scenario {lin.scenario}: closed loop linearized at t = {lin.t:g} s",
             f"  {len(lin.embedded_names)} states, {len(lin.names)} in tangent coordinates"]
    for comp, base, _ in lin.rotations:
        lines.append(f"  {base}: on SO(3), linearized in the tangent space dR = R xi^ "
                     "(3 coordinates for 9 entries)")
    for base in lin.embedded_rotations:
        lines.append(f"  {base}: on SO(3), kept as 9 entries (--embedded): 6 directions are not "
                     "motions (the symmetric part of R^T dR); at an equilibrium their eigenvalues "
                     "are 0, off one they do not split off (docs/linearize.md)")
    for comp, sl in lin.components.items():
        how = "exact directional derivatives" if lin.exact.get(comp) else "central differences"
        lines.append(f"  {comp}: {sl.stop - sl.start} states [{sl.start}:{sl.stop}], "
                     f"partial derivatives by {how}")
    lines.append(f"  max |dX/dt| (tangent coordinates) = {eq:.3g}: " +
                 ("an equilibrium" if eq < 1e-6 else "NOT an equilibrium: the tracking solution "
                  "moves, so the frozen Jacobian's eigenvalues are not the closed-loop poles "
                  "(docs/linearize.md)"))
    lines.append("states: " + ", ".join(f"[{i}] {n}" for i, n in enumerate(lin.names)))
    loop = [i for b in lin.blocks if not b["exogenous"] for i in b["index"]]
    show = list(range(len(lin.names))) if full_matrix else sorted(loop)
    if show:
        what = "A" if full_matrix else "A of the vehicle loop (rows/columns " + \
            ", ".join(map(str, show)) + "; --full for all)"
        lines.append(f"{what}:")
        with np.printoptions(precision=4, suppress=True, linewidth=160, threshold=10 ** 6):
            lines.append(str(lin.A[np.ix_(show, show)]))
    lines.append("eigenvalues by block (A is block triangular in this order; exogenous: no "
                 "state of the loop enters):")
    static = {}
    for b in lin.blocks:
        tag = "exogenous" if b["exogenous"] else "loop"
        i = b["index"][0]
        if len(b["index"]) == 1 and not np.any(lin.A[i]):
            static.setdefault((tag, b["components"][0]), []).append(b["states"][0])
            continue
        ev = sorted(b["eigenvalues"], key=lambda z: (z.real, z.imag))
        lines.append(f"  {tag}: {_states_text(b['states'])}: " + ", ".join(_fmt(z) for z in ev))
    for (tag, comp), states in static.items():
        lines.append(f"  {tag}: {len(states)} states of {comp} with dx/dt independent of every "
                     f"state (eigenvalue 0 each): {', '.join(s.split('.', 1)[1] for s in states)}")
    cmp = compare_poles(lin, eps_of(lin))
    poles = lin.poles
    if poles is not None:
        if poles["p"] is None:
            lines.append("pole placement: explicit coefficients a0..a4, roots "
                         + ", ".join(_fmt(z) for z in poles["roots"]) + " (x3 axes)")
        else:
            lines.append(f"pole placement (s + {poles['p']:g})^5 per axis ({poles['component']}): "
                         f"-{poles['p']:g} x 15; yaw rate -k_Omega/I0_33 = {poles['yaw']:g}")
    if cmp is not None and eq > 1e-6:
        lines.append(f"  not compared: the state at t = {lin.t:g} s is no equilibrium")
    elif cmp is not None:
        lines.append(f"  eigenvalues of the loop within {cmp['bound']:.3g} of -{cmp['p']:g} "
                     f"(bound p (31 eps)^(1/5), eps = {cmp['eps']:.3g}): {cmp['found']} "
                     f"(expected {cmp['expected']}); the {cmp['expected']} nearest within "
                     f"{cmp['max_dist']:.3g}, the next at {cmp['next_dist']:.3g}")
    return lines


def write(lin, path):
    """The linearization as .npz (A, names, J, embedded names, X, dX/dt in tangent
    coordinates, eigenvalues, t) or .csv
    (A with the state names as header and first column)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npz":
        np.savez(path, A=lin.A, names=np.array(lin.names), J=lin.J, dX=lin.dX,
                 embedded_names=np.array(lin.embedded_names), X=lin.X, t=lin.t,
                 eigenvalues=lin.eigenvalues)
    elif path.suffix == ".csv":
        import csv
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["state"] + lin.names)
            for n, row in zip(lin.names, lin.A):
                w.writerow([n] + [repr(float(v)) for v in row])
    else:
        raise MasterError(f"--out {path}: write .npz or .csv")
    return path

