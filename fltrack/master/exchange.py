"""The exchange step: outputs passed to inputs at one instant, in feedthrough order, with
algebraic loops solved by iteration.

One routine for every master: the co-simulation master (at initialization and after each
step), the coupled model-exchange master (at every right-hand side and in the event
iteration) and the monolithic solution of the cores.

The words, with one meaning each:

* **feedthrough order**: the order of the components in which every component comes after
  the sources of the inputs its outputs depend on directly (``wiring.feedthrough_order``);
  the members of an algebraic loop stand together.
* an **early link** drives an input from a component *earlier* in that order and outside
  the destination's loop: its value at this instant is known before the destination's
  outputs are read, so it is set first.
* a **late link** drives an input from the component itself or a *later* one, outside any
  loop; by the order, no output of the destination depends on that input at this instant,
  so it is set once every output has been read.
* a **loop link** joins two members of one algebraic loop (:attr:`ExchangePlan.loops`):
  its value is the unknown of the loop's equations u = g(u) (g: set the loop's inputs,
  read its members' outputs), solved at every exchange by :class:`LoopSolver`.

Unit conversions of links (``Link.conversion``) are applied as values are passed.

After :meth:`ExchangePlan.resolve` every input holds the value of its source at this
instant (a loop's to within its tolerance), and every output read is consistent with the
inputs it depends on.
"""
import math
from collections.abc import Callable, MutableSequence, Sequence
from dataclasses import dataclass

from .errors import MasterError
from .wiring import Coupling

#: (position among the destination's connected inputs, source component index, position
#: of the source variable among the source's fetched outputs)
LinkIndex = tuple[int, int, int]

LOOP_METHODS = ("auto", "fixed-point", "newton")
#: an iteration that leaves more than this fraction of the residual is slow: auto turns from
#: fixed-point to Newton, Newton rebuilds the Jacobian it kept
SLOW = 0.25


@dataclass
class LoopOptions:
    """How algebraic loops are solved: ``method`` fixed-point, newton (finite-difference
    Jacobian, kept across iterations and communication points while it converges fast:
    rebuilt after an iteration that leaves more than a quarter of the residual, or after
    three iterations with it that did not converge) or
    auto (fixed-point, turning to Newton when an iteration leaves more than a quarter of the
    residual); converged when every loop input changes by at most ``tolerance`` (1 + |u|);
    at most ``max_iterations`` iterations per exchange."""
    method: str = "auto"
    tolerance: float = 1e-10
    max_iterations: int = 100

    def check(self):
        if self.method not in LOOP_METHODS:
            raise MasterError(f"algebraic loops: unknown method {self.method!r}; choose one of "
                              + ", ".join(LOOP_METHODS))
        if not (isinstance(self.tolerance, (int, float)) and self.tolerance > 0
                and math.isfinite(self.tolerance)):
            raise MasterError(f"algebraic loops: tolerance must be > 0, got {self.tolerance!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise MasterError("algebraic loops: max_iterations must be an integer >= 1, got "
                              f"{self.max_iterations!r}")
        return self


@dataclass
class LoopStats:
    """Counts over a run: solves (exchanges that solved a loop), iterations, evaluations of
    the loop function g (each: set the loop's inputs, read its outputs), Jacobians built."""
    solves: int = 0
    iterations: int = 0
    evaluations: int = 0
    jacobians: int = 0
    max_iterations: int = 0
    max_residual: float = 0.0

    def as_dict(self):
        return {k: getattr(self, k) for k in ("solves", "iterations", "evaluations", "jacobians",
                                              "max_iterations", "max_residual")}


class ExchangePlan:
    """The links of a checked system as indices, split into early, late and loop links, by
    component in feedthrough order (see the module docstring)."""

    def __init__(self, coupling: Coupling, loop_options: LoopOptions | None = None):
        order = coupling.order
        idx = {n: i for i, n in enumerate(order)}
        self.order: list[str] = list(order)
        #: per component, its connected inputs in link order (the order of its input buffer)
        self.inputs: list[list[str]] = [[l.dst_var for l in coupling.links[n]] for n in order]
        #: per component, its fetched outputs (the order of what its read returns)
        self.outputs: list[list[str]] = [list(coupling.fetch[n]) for n in order]
        #: per component, every link into it
        self.links: list[list[LinkIndex]] = [
            [(k, idx[l.src], coupling.fetch[l.src].index(l.src_var))
             for k, l in enumerate(coupling.links[n])] for n in order]
        #: per component, (input position, factor, offset) of its links that convert units
        self.conversions: list[list[tuple[int, float, float]]] = [
            [(k, l.conversion.factor, l.conversion.offset)
             for k, l in enumerate(coupling.links[n]) if l.conversion is not None]
            for n in order]
        self._factor = [{k: (f, o) for k, f, o in conv} for conv in self.conversions]
        loop_of = {}
        #: the algebraic loops as (first, stop) ranges of component indices in the order
        self.loops: list[tuple[int, int]] = []
        for members in coupling.loops:
            ks = sorted(idx[m] for m in members)
            if ks != list(range(ks[0], ks[-1] + 1)):
                raise MasterError(f"internal error: loop {members} is not consecutive in the order")
            self.loops.append((ks[0], ks[-1] + 1))
            for k in ks:
                loop_of[k] = len(self.loops) - 1
        self.loop_names = [list(m) for m in coupling.loops]
        same = lambda i, s: i in loop_of and loop_of.get(s) == loop_of[i]
        self.early: list[list[LinkIndex]] = [[x for x in links if x[1] < i and not same(i, x[1])]
                                             for i, links in enumerate(self.links)]
        self.late: list[list[LinkIndex]] = [[x for x in links if x[1] >= i and not same(i, x[1])]
                                            for i, links in enumerate(self.links)]
        #: per loop, its loop links as (destination index, input position, source, position)
        self.loop_links: list[list[tuple[int, int, int, int]]] = [
            [(i, k, s, p) for i in range(a, b) for k, s, p in self.links[i] if same(i, s)]
            for a, b in self.loops]
        #: the order in blocks (first, stop, loop number or None): one component, or a loop
        self.blocks: list[tuple[int, int, int | None]] = []
        i = 0
        while i < len(order):
            if i in loop_of:
                self.blocks.append((*self.loops[loop_of[i]], loop_of[i]))
                i = self.loops[loop_of[i]][1]
            else:
                self.blocks.append((i, i + 1, None))
                i += 1
        self.loop_options = (loop_options or LoopOptions()).check()
        self.solvers = [LoopSolver(self, j) for j in range(len(self.loops))]
        self.stats = LoopStats()

    def __len__(self):
        return len(self.order)

    def remapped(self, inputs: list[list[str]], outputs: list[list[str]]) -> "ExchangePlan":
        """The same plan on other buffers: component i's input buffer in the order of
        inputs[i] and its read returning outputs[i] (e.g. a model core's whole input and
        output vectors, so nothing is copied in between).  Every connected input and every
        link source must be in them."""
        import copy
        new = copy.copy(self)
        kmap = [[names.index(v) for v in old] for names, old in zip(inputs, self.inputs)]
        pmap = [[names.index(v) if v in names else None for v in old]
                for names, old in zip(outputs, self.outputs)]
        link = lambda i, x: (kmap[i][x[0]], x[1], pmap[x[1]][x[2]])
        new.inputs, new.outputs = [list(v) for v in inputs], [list(v) for v in outputs]
        new.links = [[link(i, x) for x in links] for i, links in enumerate(self.links)]
        new.early = [[link(i, x) for x in links] for i, links in enumerate(self.early)]
        new.late = [[link(i, x) for x in links] for i, links in enumerate(self.late)]
        new.loop_links = [[(i, kmap[i][k], s, pmap[s][p]) for i, k, s, p in ll]
                          for ll in self.loop_links]
        new.conversions = [[(kmap[i][k], f, o) for k, f, o in conv]
                           for i, conv in enumerate(self.conversions)]
        new._factor = [{k: (f, o) for k, f, o in conv} for conv in new.conversions]
        new.stats = LoopStats()
        new.solvers = [LoopSolver(new, j) for j in range(len(new.loops))]
        return new

    def _value(self, i, k, y):
        conv = self._factor[i].get(k)
        return y if conv is None else conv[0] * y + conv[1]

    def resolve(self, inputs: Sequence[MutableSequence[float]],
                read: Callable[[int], Sequence[float]], write: Callable[[int], None],
                before_read: Callable[[int], None] | None = None, t: float | None = None) -> list:
        """Pass outputs to inputs at one instant.

        inputs[i]: component i's input buffer (in :attr:`inputs` order), filled here;
        write(i): hands inputs[i] to component i; read(i): component i's fetched outputs
        now (in :attr:`outputs` order); before_read(i), if given, runs after component i's
        early inputs are set and before its outputs are read (the event iteration's
        discrete update).  t: the time, for messages.  Returns the outputs read, by
        component."""
        ys = [None] * len(self.order)
        early, late, fac = self.early, self.late, self._factor
        for a, b, loop in self.blocks:
            for i in range(a, b):
                if early[i]:
                    u = inputs[i]
                    if fac[i]:
                        for k, s, p in early[i]:
                            u[k] = self._value(i, k, ys[s][p])
                    else:
                        for k, s, p in early[i]:
                            u[k] = ys[s][p]
                    write(i)
                if before_read is not None:
                    before_read(i)
            if loop is None:
                ys[a] = read(a)
            else:
                self.solvers[loop].solve(inputs, read, write, ys, t)
        for i, links in enumerate(late):
            if links:
                u = inputs[i]
                for k, s, p in links:
                    u[k] = self._value(i, k, ys[s][p])
                write(i)
        return ys

    def solve_loop(self, loop: int, inputs, read, write, ys, t=None):
        """Solve loop number ``loop`` with its members' early inputs already set; fills ys[i]
        of its members (the Gauss-Seidel step, after the members stepped)."""
        self.solvers[loop].solve(inputs, read, write, ys, t)


class LoopSolver:
    """Solves one algebraic loop u = g(u) at an exchange (see :class:`LoopOptions`).  The
    unknowns u are the loop links' destination inputs, warm-started from the values they
    hold; g sets them, reads the members' outputs and returns the sources' values."""

    def __init__(self, plan: ExchangePlan, j: int):
        self.plan = plan
        self.first, self.stop = plan.loops[j]
        self.links = plan.loop_links[j]
        self.names = plan.loop_names[j]
        self.jacobian = None     # reused while Newton converges (chord iteration)

    def _g(self, u, inputs, read, write, ys):
        plan = self.plan
        for (i, k, _, _), v in zip(self.links, u):
            inputs[i][k] = v
        for i in range(self.first, self.stop):
            write(i)
        for i in range(self.first, self.stop):
            ys[i] = list(read(i))
        plan.stats.evaluations += 1
        return [plan._value(i, k, ys[s][p]) for i, k, s, p in self.links]

    def solve(self, inputs, read, write, ys, t=None):
        opts, stats = self.plan.loop_options, self.plan.stats
        u = [float(inputs[i][k]) for i, k, _, _ in self.links]
        gu = self._g(u, inputs, read, write, ys)
        newton = opts.method == "newton"
        rebuild = False
        since_build = 0            # Newton iterations with the Jacobian in hand
        last = math.inf
        for it in range(1, opts.max_iterations + 2):
            r = [a - b for a, b in zip(gu, u)]
            worst, res = self._residual(r, u)
            if res <= 1.0:
                self._done(it - 1, res * opts.tolerance)
                for (i, k, _, _), v in zip(self.links, gu):   # inputs hold their sources'
                    inputs[i][k] = v                          # latest values
                for i in range(self.first, self.stop):
                    write(i)
                return
            if it > opts.max_iterations or not res < math.inf:
                break
            slow = res > SLOW * last   # the last iteration did not cut the residual enough
            if slow and not newton and opts.method == "auto":
                newton = True
            elif newton and (slow or since_build >= 3):
                rebuild = True         # the Jacobian kept from earlier no longer serves
            last = res
            if newton:
                if self.jacobian is None or rebuild:
                    self._build_jacobian(u, gu, inputs, read, write, ys)
                    rebuild = False
                    since_build = 0
                since_build += 1
                step = self._newton_step(r)
                if step is None:
                    break
                u = [a + d for a, d in zip(u, step)]
            else:
                u = gu
            stats.iterations += 1
            gu = self._g(u, inputs, read, write, ys)
        i, k, _, _ = self.links[worst]
        who = f"{self.plan.order[i]}.{self.plan.inputs[i][k]}"
        when = "" if t is None else f" at t = {t:.6g} s"
        raise MasterError(f"algebraic loop {{{', '.join(self.names)}}} did not converge{when}: "
                          f"{'Newton' if newton else 'fixed-point'} iteration, "
                          f"{opts.max_iterations} iterations at most, largest residual "
                          f"{abs(r[worst]):.3g} at '{who}' (tolerance {opts.tolerance:g})",
                          component=self.plan.order[i], variable=self.plan.inputs[i][k], time=t)

    def _residual(self, r, u):
        """(index, size) of the largest residual, scaled by tolerance (1 + |u|): <= 1 is
        converged; a NaN is infinitely large."""
        tol = self.plan.loop_options.tolerance
        worst, res = 0, 0.0
        for n, (ri, ui) in enumerate(zip(r, u)):
            e = abs(ri) / (tol * (1.0 + abs(ui))) if ri == ri else math.inf
            if e > res:
                worst, res = n, e
        return worst, res

    def _done(self, iterations, residual):
        stats = self.plan.stats
        stats.solves += 1
        stats.max_iterations = max(stats.max_iterations, iterations)
        stats.max_residual = max(stats.max_residual, residual)

    def _build_jacobian(self, u, gu, inputs, read, write, ys):
        """dg/du - I by forward differences at u (one evaluation of g per unknown)."""
        import numpy as np
        n = len(u)
        J = np.empty((n, n))
        for j in range(n):
            h = 1e-7 * max(1.0, abs(u[j]))
            up = list(u)
            up[j] += h
            gp = self._g(up, inputs, read, write, ys)
            J[:, j] = [(a - b) / h for a, b in zip(gp, gu)]
        self.jacobian = J - np.eye(n)
        self.plan.stats.jacobians += 1

    def _newton_step(self, r):
        """du solving (dg/du - I) du = -r with the Jacobian kept (None if it is singular)."""
        import numpy as np
        try:
            step = np.linalg.solve(self.jacobian, -np.asarray(r))
        except np.linalg.LinAlgError:
            self.jacobian = None
            return None
        return step.tolist() if np.isfinite(step).all() else None


def runs(links: Sequence[LinkIndex]) -> list[tuple[int, int, int]]:
    """A component's links as contiguous (source, start, stop) runs of source outputs, in
    input order, so that its inputs can be gathered by slicing (the stepping hot path)."""
    out = []
    for _, a, b in links:
        if out and out[-1][0] == a and out[-1][2] == b:
            out[-1][2] = b + 1
        else:
            out.append([a, b, b + 1])
    return [tuple(r) for r in out]


def gather(outs: Sequence[Sequence[float]], source_runs) -> list[float]:
    """The input values of one component from the outputs of all (see :func:`runs`)."""
    values = []
    for a, b, e in source_runs:
        values += outs[a][b:e]
    return values


def convert(values: list, conversions: Sequence[tuple[int, float, float]]) -> list:
    """values with the unit conversions (input position, factor, offset) applied."""
    for k, f, o in conversions:
        values[k] = f * values[k] + o
    return values
