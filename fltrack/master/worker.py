"""The worker process of an isolated FMU (:mod:`fltrack.master.isolation`):
``python -m fltrack.master.worker <socket fd> <page fd> <master pid>``.

It loads one FMU with the master's own instance class and executes the calls it receives,
in order: (sequence number, method, arguments, answer?).  Before each call it writes the
sequence number into the shared page, so that the master can name the call a crash or a
hang happened in.  A call that needs no answer and fails keeps its error for the next
answer, and the calls in between are skipped.  Every answer is (result, error, log): error
is (message, component, variable, time) of a MasterError, log the FMU's messages since the
last answer as (instance, status, text).

SIGINT, SIGTERM and SIGHUP are ignored (a terminal or a service manager sends them to the
whole process group: the master decides what they do and closes the worker); the worker dies with
the master (PR_SET_PDEATHSIG on Linux, and an end of file on its socket)."""
import ctypes
import mmap
import os
import signal
import struct
import sys
from multiprocessing.connection import Connection

from .errors import MasterError, Terminated
from .fmi_log import FmiLogger


class ForwardingLogger(FmiLogger):
    """An FmiLogger that also keeps the raw messages for the next answer to the master."""

    def __init__(self):
        super().__init__()
        self.pending = []

    def record(self, instance, status, message):
        super().record(instance, status, message)
        self.pending.append((instance, status, message))

    def take(self):
        out, self.pending = self.pending, []
        return out


def _die_with_parent(parent):
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # the master ended before prctl
        sys.exit(0)


class Worker:
    def __init__(self):
        self.logger = ForwardingLogger()
        self.inst = None
        self.states = {}
        self.next_state = 0

    def load(self, kind, name, path, info, unzipdir, solver_options):
        from .instances import Fmu3Instance, FmuInstance
        from .model_exchange import MeCsInstance
        if kind == "cs2":
            self.inst = FmuInstance(name, path, info, unzipdir, self.logger)
        elif kind == "cs3":
            self.inst = Fmu3Instance(name, path, info, unzipdir, self.logger)
        elif kind == "me":
            self.inst = MeCsInstance(name, path, info, unzipdir, self.logger, solver_options)
        else:
            raise MasterError(f"component '{name}': no worker for components of kind {kind!r}",
                              component=name)

    def get_outputs(self, t):
        return list(self.inst.get_outputs(t))

    def save_state(self):
        self.next_state += 1
        self.states[self.next_state] = self.inst.save_state()
        return self.next_state

    def restore_state(self, key):
        self.inst.restore_state(self.states[key])

    def free_state(self, key):
        self.inst.free_state(self.states.pop(key))

    def close(self):
        if self.inst is not None:
            self.inst.close()

    def call(self, method, args):
        own = getattr(self, method, None) if method in (
            "load", "get_outputs", "save_state", "restore_state", "free_state", "close") else None
        if own is not None:
            return own(*args)
        return getattr(self.inst, method)(*args)


def main(argv):
    fd, page_fd, parent = int(argv[1]), int(argv[2]), int(argv[3])
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):   # sent to the whole group too
        signal.signal(sig, signal.SIG_IGN)
    _die_with_parent(parent)
    conn = Connection(fd)
    page = mmap.mmap(page_fd, mmap.PAGESIZE)
    worker = Worker()
    failed = None
    name = "?"
    while True:
        try:
            seq, method, args, answer = conn.recv()
        except (EOFError, OSError):
            break
        struct.pack_into("<Q", page, 0, seq)
        if method == "load":
            name = args[1]
        result, error = None, failed
        if failed is None:
            try:
                result = worker.call(method, args)
            except MasterError as exc:
                error = (exc.reason, exc.component, exc.variable, exc.time,
                         exc.how if isinstance(exc, Terminated) else None)
            except Exception as exc:
                error = (f"component '{name}': internal error in its worker process ({method}): "
                         f"{type(exc).__name__}: {exc}", name, None, None, None)
        if answer:
            conn.send((result if error is None else None, error, worker.logger.take()))
            failed = None
        else:
            failed = error
        if method == "close":
            break
    conn.close()


if __name__ == "__main__":
    main(sys.argv)
