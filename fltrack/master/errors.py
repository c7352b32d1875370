"""The one error type of the masters, and the "did you mean" helper of their messages."""
import difflib
from collections.abc import Iterable


class MasterError(RuntimeError):
    """A simulation that cannot start or cannot go on.  The message names what is at fault;
    component, variable and time say it again for programs, log holds the FMU's own
    messages as (status, text)."""

    def __init__(self, message: str, component: str | None = None, variable: str | None = None,
                 time: float | None = None, log: Iterable = ()):
        self.component = component
        self.variable = variable
        self.time = time
        self.log = list(log)
        #: the message without the FMU log (what a worker process sends back to the master)
        self.reason = message
        if self.log:
            message += "\n  FMU log:\n" + "\n".join(f"    [{s}] {m}" for s, m in self.log)
        super().__init__(message)


def suggest(name: str, options: Iterable[str]) -> str:
    """' (did you mean 'x'?)' for the closest of options, or ''."""
    close = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Terminated(MasterError):
    """An FMU asked to end the simulation (FMI 2: fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true; FMI 3: fmi3DoStep's terminateSimulation;
    Model Exchange: terminateSimulation from the event update or from
    completedIntegratorStep).  Not a failure: the masters end the run there, keep every
    completed row and report it (summary.json status "terminated"); time is the FMU's time
    when it asked.  A MasterError, so that code that does not know it treats it as one."""

    def __init__(self, component: str, fmu: str, time: float | None, how: str, log: Iterable = ()):
        when = "" if time is None else f" at t = {time:.6g} s"
        super().__init__(f"component '{component}' ({fmu}) asked to end the simulation{when} "
                         f"({how})", component=component, time=time, log=log)
        self.how = how

    @classmethod
    def again(cls, reason: str, component: str, time: float | None, how: str, log: Iterable = ()):
        """The same request with its message as it was worded (a worker process's answer)."""
        exc = cls.__new__(cls)
        MasterError.__init__(exc, reason, component=component, time=time, log=log)
        exc.how = how
        return exc

    @property
    def message(self) -> str | None:
        """The FMU's own words: the last message it logged, or None."""
        return self.log[-1][1] if self.log else None

    def as_dict(self) -> dict:
        """What summary.json says of it."""
        return {"component": self.component, "time": self.time, "how": self.how,
                "message": self.message}
