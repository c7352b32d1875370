"""FMI logging: the one FMI 2 logger callback of the process (messages dispatched to the
FmiLogger of each master or test), the FMI 3 log callback, and the FMI status codes."""
import ctypes

from .errors import MasterError

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 1, 2, 3, 4
#: status names by code (FMI 2; FMI 3 has the same first five)
STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class LogDispatch:
    """The one FMI logger of the process, dispatching to the FmiLogger of each instance.

    FMI 2 loggers are variadic (printf-style); fmpy formats messages through a small C
    proxy (``fmpy.logging.addLoggerProxy``) that keeps a *single* global Python callback,
    the one registered last.  Registering one callback per logger, as fltrack once did,
    sends every instance's messages to the newest logger and, once that logger is garbage
    collected, makes the next message call freed memory (a segfault, seen in a test that
    audited an FMU after a co-simulation had ended).  So the callback registered with the
    proxy is this permanent dispatcher; each FmiLogger passes its own id as the FMI
    componentEnvironment, which the FMU hands back with every message.  Messages from
    instances created with fmpy's default callbacks (no environment) are printed as fmpy
    prints them.  ``ensure()`` re-registers the dispatcher (cheap), in case other code
    registered a logger of its own since; it is called before every instantiation and at
    the start of every run.  Code that registers loggers with the proxy from other threads
    while a co-simulation runs can still redirect its messages (fmpy's limitation)."""

    def __init__(self):
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free
        import weakref
        self.loggers = weakref.WeakValueDictionary()
        self._ids = iter(range(1, 2 ** 62))
        self._types = (fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE(calloc), fmi2CallbackFreeMemoryTYPE(free))
        self.thunk = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.allocateMemory, self.callbacks.freeMemory = self._types[2:]
        try:
            from fmpy.logging import addLoggerProxy
        except Exception:  # pragma: no cover - no proxy: messages arrive unformatted
            addLoggerProxy = None
        self._add = addLoggerProxy
        self.ensure()

    def ensure(self):
        self.callbacks.logger = self.thunk
        if self._add is not None:
            self._add(ctypes.byref(self.callbacks))  # callbacks.logger is now the proxy

    def _log(self, env, instance, status, category, message):
        logger = self.loggers.get(env) if env else None
        if logger is not None:
            logger.record(instance, status, message)
        else:  # fmpy's default callbacks: print, as fmpy.fmi1.printLogMessage does
            label = STATUS[status].upper() if 0 <= status < len(STATUS) else str(status)
            print(f"[{label}] {message.decode(errors='replace') if message else ''}")

    def register(self, logger):
        """fmi2CallbackFunctions for one FmiLogger: the proxy, and its id as environment."""
        key = next(self._ids)
        self.loggers[key] = logger
        cb = self._types[0]()
        cb.logger = self.callbacks.logger
        cb.allocateMemory, cb.freeMemory = self._types[2:]
        cb.componentEnvironment = key
        return cb


_DISPATCH = None


def _dispatch():
    global _DISPATCH
    if _DISPATCH is None:
        _DISPATCH = LogDispatch()
    return _DISPATCH


class FmiLogger:
    """Collects the FMI log messages of the instances of one master (or test) by instance
    name: (status, text) pairs, with a count of errors.  ``callbacks`` are the
    fmi2CallbackFunctions to instantiate an FMI 2 FMU with; :meth:`fmi3_callback` gives
    the FMI 3 log callback of one instance."""

    def __init__(self, echo=False):
        self._messages = {}
        self.errors = 0
        self.echo = echo
        self.callbacks = _dispatch().register(self)

    @staticmethod
    def ensure():
        _dispatch().ensure()

    def record(self, instance, status, message):
        name = instance.decode(errors="replace") if instance else ""
        text = message.decode(errors="replace") if message else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self._messages.setdefault(name, []).append((label, text))
        if status >= FMI_ERROR:
            self.errors += 1
        if self.echo:
            print(f"[{name}] {label}: {text}")

    def clear(self):
        """Forget every message (an instance reset for another run)."""
        self._messages = {}
        self.errors = 0

    def mark(self):
        return (self.errors, {k: len(v) for k, v in self._messages.items()})

    def rollback(self, mark):
        """Forget the messages logged since mark (a rolled-back trial step)."""
        self.errors = mark[0]
        for k in list(self._messages):
            self._messages[k] = self._messages[k][:mark[1].get(k, 0)]

    def check_since(self, mark):
        if self.errors != mark[0]:
            for name, msgs in self._messages.items():
                new = msgs[mark[1].get(name, 0):]
                errs = [(s, m) for s, m in new if s in ("error", "fatal")]
                if errs:
                    raise MasterError(f"component '{name}' reported an error", component=name,
                                      log=errs)

    def errors_of(self, name):
        return sum(1 for s, _ in self._messages.get(name, ()) if s in ("error", "fatal"))

    def messages(self, name, min_status="warning"):
        rank = {s: i for i, s in enumerate(STATUS)}
        return [(s, m) for s, m in self._messages.get(name, []) if rank.get(s, 9) >= rank[min_status]]

    def fmi3_callback(self, name: str) -> "Fmi3Log":
        """An fmi3LogMessageCallback recording into this logger as instance name (keep the
        returned object alive as long as the instance)."""
        return Fmi3Log(self, name)


class Fmi3Log:
    """fmi3LogMessageCallback collecting messages of one instance into an FmiLogger (FMI 3
    messages are plain strings, no printf proxy needed)."""

    def __init__(self, logger: FmiLogger, name: str):
        from fmpy.fmi3 import fmi3LogMessageCallback
        self.logger = logger
        self.name = name.encode()
        self.callback = fmi3LogMessageCallback(self._log)

    def _log(self, env, status, category, message):
        self.logger.record(self.name, status, message)
