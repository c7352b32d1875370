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
