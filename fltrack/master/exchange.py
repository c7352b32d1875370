"""The exchange step: outputs passed to inputs at one instant, in feedthrough order.

One routine for every master: the co-simulation master (at initialization and after each
Jacobi step), the coupled model-exchange master (at every right-hand side and in the event
iteration) and the monolithic reference of the cores.

The words, with one meaning each:

* **feedthrough order**: the order of the components in which every component comes after
  the sources of the inputs its outputs depend on directly (``wiring.feedthrough_order``).
* an **early link** drives an input from a component *earlier* in that order: its value at
  this instant is known before the destination's outputs are read, so it is set first.
* a **late link** drives an input from the component itself or a *later* one; by the
  order, no output of the destination depends on that input at this instant, so it is set
  once every output has been read.

After :meth:`ExchangePlan.resolve` every input holds the value of its source at this
instant, and every output read is consistent with the inputs it depends on.
"""
from collections.abc import Callable, MutableSequence, Sequence

from .wiring import Coupling

#: (position among the destination's connected inputs, source component index, position
#: of the source variable among the source's fetched outputs)
LinkIndex = tuple[int, int, int]


class ExchangePlan:
    """The links of a checked system as indices, split into early and late, by component
    in feedthrough order (see the module docstring)."""

    def __init__(self, coupling: Coupling):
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
        self.early: list[list[LinkIndex]] = [[x for x in links if x[1] < i]
                                             for i, links in enumerate(self.links)]
        self.late: list[list[LinkIndex]] = [[x for x in links if x[1] >= i]
                                            for i, links in enumerate(self.links)]

    def __len__(self):
        return len(self.order)

    def resolve(self, inputs: Sequence[MutableSequence[float]],
                read: Callable[[int], Sequence[float]], write: Callable[[int], None],
                before_read: Callable[[int], None] | None = None) -> list:
        """Pass outputs to inputs at one instant.

        inputs[i]: component i's input buffer (in :attr:`inputs` order), filled here;
        write(i): hands inputs[i] to component i; read(i): component i's fetched outputs
        now (in :attr:`outputs` order); before_read(i), if given, runs after component i's
        early inputs are set and before its outputs are read (the event iteration's
        discrete update).  Returns the outputs read, by component."""
        n = len(self.order)
        ys = [None] * n
        early, late = self.early, self.late
        for i in range(n):
            if early[i]:
                u = inputs[i]
                for k, s, p in early[i]:
                    u[k] = ys[s][p]
                write(i)
            if before_read is not None:
                before_read(i)
            ys[i] = read(i)
        for i in range(n):
            if late[i]:
                u = inputs[i]
                for k, s, p in late[i]:
                    u[k] = ys[s][p]
                write(i)
        return ys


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
