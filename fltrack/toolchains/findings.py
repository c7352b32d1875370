"""The findings of the compliance gates (compliance.py, probe.py): :class:`Finding`, graded
error or warning, and how a group of one kind reads in a report (:data:`KINDS`)."""
from dataclasses import dataclass


ERROR, WARNING = "error", "warning"
#: how many subjects a grouped line names
FIRST = 5


@dataclass(frozen=True)
class Finding:
    """One finding of one gate.

    severity: ERROR or WARNING; source: the gate ("fmpy validate", "fmutool", "audit",
    "masters", "probe"); message: what is wrong and what follows from it; kind and subject:
    findings of one kind (a key of :data:`KINDS`) are grouped in a report, naming their
    subjects; stops_run: fltrack's masters cannot run the FMU (only errors)."""
    severity: str
    source: str
    message: str
    kind: str = ""
    subject: str = ""
    stops_run: bool = False

    def __str__(self):
        return f"{self.source}: {self.message}"

    def to_json(self):
        return dict(severity=self.severity, source=self.source, message=self.message,
                    kind=self.kind, subject=self.subject, stops_run=self.stops_run)


def error_finding(source, message, kind="", subject="", stops_run=False):
    return Finding(ERROR, source, message, kind, subject, stops_run)


def warning_finding(source, message, kind="", subject=""):
    return Finding(WARNING, source, message, kind, subject)


#: kind -> how a group of them reads: "<n> <plural>: <subjects>[ -- <note>]"
KINDS = {
    "no description": ("variables have no description", ""),
    "no unit": ("Real variables have no unit", ""),
    "undefined unit": ("variables declare a unit without a UnitDefinitions entry",
                       "fltrack's masters compare units by definition and read an SI name "
                       "where they can parse it; fmpy's simulate_fmu refuses such an FMU"),
    "undefined display unit": ("variables declare a display unit that is not defined", ""),
    "illegal name": ("variable names are not legal under the declared naming convention",
                     "fltrack's masters use names as they are; hosts that parse structured "
                     "names may misread them"),
    "no dependencies": ("outputs declare no dependencies",
                        "by the FMI rule each depends on every input; fltrack's masters treat "
                        "it so and iterate algebraic loops"),
    "not real": ("inputs and outputs are not Real",
                 "fltrack's masters record them but connect Real (Float32/Float64) variables "
                 "only; an unconnected input keeps its start value or the value given"),
    "array": ("variables are arrays",
              "fltrack's masters connect, set and record them element by element (name[i], "
              "row-major); structural parameters stay at their start values"),
}


# ---------------------------------------------------------------------- capability flags
def capability_flag(iface, name):
    value = getattr(iface, name, False)
    return value in (True, "true", "1") if isinstance(value, (str, bool)) else bool(value)


#: FMI 2 capability flag -> its FMI 3 name
FMI3_FLAGS = {"canGetAndSetFMUstate": "canGetAndSetFMUState",
               "canSerializeFMUstate": "canSerializeFMUState",
               "providesDirectionalDerivative": "providesDirectionalDerivatives"}
#: why several instances in one process matter
SEVERAL = ("a formation has several instances, and 'fltrack convergence' and 'verify' "
           "instantiate every FMU again for each run")
