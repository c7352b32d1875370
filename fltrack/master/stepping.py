"""The co-simulation master's stepping hot path (fltrack.master.cosim): inputs copied
buffer to buffer between FMU instances (:func:`direct_inputs`), the fused Gauss-Seidel step
that makes a step's C calls from one flat loop (:func:`fused_calls`, :func:`fused_advance`)
and an instance that asked to end the run (:class:`Ended`)."""
import ctypes
from functools import partial

from .errors import MasterError, Terminated
from .fmi_log import FMI_WARNING
from .instances import Fmu3Instance, FmuInstance

_memmove = ctypes.CFUNCTYPE(ctypes.c_void_p)(ctypes.cast(ctypes.memmove, ctypes.c_void_p).value)


def direct_inputs(dst, source_runs, instances):
    """For an FMU instance dst whose inputs all come from FMU instances (FMI 2 or 3, with
    no unit conversion): a callable(t) that copies the sources' output buffers (what their
    last get_outputs returned) straight into dst's input buffer, one memmove per run of
    :func:`fltrack.master.exchange.runs` (source, first, stop), and sets them with one
    fmi2SetReal / fmi3SetFloat64 -- what set_inputs(gather(outs, runs), t) does, without
    making a Python float of each value.  None when this does not apply."""
    kinds = (FmuInstance, Fmu3Instance)
    if not (isinstance(dst, kinds) and source_runs
            and all(isinstance(instances[a], kinds) for a, _, _ in source_runs)):
        return None
    size = ctypes.sizeof(ctypes.c_double)
    at = ctypes.addressof(dst._in_val)
    copies = []
    for a, b, e in source_runs:
        src = ctypes.addressof(instances[a]._out_val) + b * size
        copies.append(partial(_memmove, ctypes.c_void_p(at), ctypes.c_void_p(src),
                              ctypes.c_size_t((e - b) * size)))
        at += (e - b) * size
    if at != ctypes.addressof(dst._in_val) + dst._n_in * size:
        raise MasterError(f"internal error: the links into '{dst.name}' do not fill its inputs")
    send = dst.set_buffered_inputs

    def copy_and_set(t):
        for copy in copies:
            copy()
        send(t)
    copy_and_set.copies = tuple(copies)   # (the fused Gauss-Seidel step calls them itself)
    return copy_and_set


def fused_calls(inst, direct, sources):
    """[(i, instance, input copies, set, step, get)] of a Gauss-Seidel step's components in
    order (:meth:`FmuInstance.raw_calls`), when every one is an FMI 2 FMU instance whose
    inputs come buffer to buffer (:func:`direct_inputs`) or that has none; else None."""
    out = []
    for i, c in enumerate(inst):
        calls = c.raw_calls() if type(c) is FmuInstance else None
        if calls is None or (sources[i] is not None and direct[i] is None):
            return None
        setf, stepf, getf = calls
        copies = direct[i].copies if direct[i] is not None else ()
        out.append((i, c, copies, setf if direct[i] is not None else None, stepf, getf))
    return out


def fused_advance(fused, end_at):
    """advance(t, h) of a Gauss-Seidel step over :func:`fused_calls`' list: the same C calls
    in the same order as the master's general step (copy each input run, set, step, get),
    made from one flat loop instead of five Python calls deep.  end_at(i, exc, t_end): what
    the master does when component i asks to end the run (a Terminated from its step)."""
    _double, _true = ctypes.c_double, ctypes.c_int(1)

    def advance(t, h):
        td, hd = _double(t), _double(h)
        for i, c, copies, setf, stepf, getf in fused:
            for copy in copies:
                copy()
            if setf is not None:
                st = setf()
                if st > FMI_WARNING:
                    c.set_status(st, t)
            st = stepf(td, hd, _true)
            if st > FMI_WARNING:
                try:
                    c.step_status(st, t)
                except Terminated as exc:
                    end_at(i, exc, t + h)   # (returns: the run ends after this step)
                    fused[i] = (i, c, (), None, stepf, getf)   # inputs no longer set
            if getf is not None:
                st = getf()
                if st > FMI_WARNING:
                    c.get_status(st, t + h)
    return advance


class Ended:
    """An instance that asked to end the simulation at the end of the current step: its
    outputs are read, its inputs no longer set (FMI 2: fmi2SetReal is not allowed after a
    discarded step)."""

    def __init__(self, inst):
        self._inst = inst

    def set_inputs(self, values, t):
        pass

    def set_buffered_inputs(self, t):
        pass

    def __getattr__(self, name):
        return getattr(self._inst, name)
