"""Shared pieces of the C plant's tests (test_c_plant.py, test_c_plant_errors.py): an FMI 2
instance driver on fmpy's low-level API, the contract's outputs and parameters, rotations."""
import ctypes
import math

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CoSimulation, fmi2EventInfo,
                       fmi2ModelExchange, fmi2Real, fmi2ValueReference)

from fltrack.master.fmi_log import FmiLogger
from fltrack.plant.interface import INTERFACE

OK, ERROR = 0, 3
NX = 18
GROUPS = ("o_world", "R", "v_world", "V_body", "Omega_body")


# ------------------------------------------------------------------ raw instances
class Inst:
    """One instance of the C plant (Model Exchange or Co-Simulation) driven through the raw
    FMI functions: statuses are returned as numbers, logged messages are kept."""

    _unzipped = {}

    def __init__(self, path, kind="cs", name="c_plant", logging=True, guid=None):
        path = str(path)
        self.md = read_model_description(path)
        if path not in Inst._unzipped:
            Inst._unzipped[path] = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.kind = kind
        self.name = name
        self.logger = FmiLogger()
        cls = FMU2Model if kind == "me" else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=Inst._unzipped[path],
                       modelIdentifier="c_plant", instanceName=name)
        self.f = self.fmu._functions
        self.logger.ensure()
        self.c = self.f["fmi2Instantiate"](
            name.encode(), fmi2ModelExchange if kind == "me" else fmi2CoSimulation,
            (guid or self.md.guid).encode(), b"file:///nonexistent",
            ctypes.byref(self.logger.callbacks), 0, int(logging))
        self.fmu.component = self.c
        self.t = 0.0

    def messages(self):
        return [m for _, m in self.logger.messages(self.name, "warning")]

    def vr(self, names):
        return (fmi2ValueReference * len(names))(*[self.vars[n].valueReference for n in names])

    def set(self, values):
        """Set each value by name (one call each; the Boolean limits through
        fmi2SetBoolean); returns the statuses."""
        return [self.f["fmi2SetBoolean"](self.c, self.vr([n]), 1, (ctypes.c_int * 1)(int(v)))
                if self.vars[n].type == "Boolean" else
                self.f["fmi2SetReal"](self.c, self.vr([n]), 1, (fmi2Real * 1)(float(v)))
                for n, v in values.items()]

    def get(self, names):
        vals = (fmi2Real * len(names))()
        st = self.f["fmi2GetReal"](self.c, self.vr(names), len(names), vals)
        assert st == OK, (st, self.messages())
        return list(vals)

    def init(self, params=None, start=0.0):
        st = [self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start, 0, 0.0)]
        self.t = start
        st += self.set(params or {})
        st.append(self.f["fmi2EnterInitializationMode"](self.c))
        st.append(self.f["fmi2ExitInitializationMode"](self.c))
        if self.kind == "me" and st[-1] == OK:
            info = fmi2EventInfo()
            st.append(self.f["fmi2NewDiscreteStates"](self.c, ctypes.byref(info)))
            st.append(self.f["fmi2EnterContinuousTimeMode"](self.c))
        return st

    def step(self, h):
        st = self.f["fmi2DoStep"](self.c, self.t, h, 1)
        if st == OK:
            self.t += h
        return st

    def set_x(self, x):
        return self.f["fmi2SetContinuousStates"](self.c, (fmi2Real * NX)(*x), NX)

    def dx(self):
        d = (fmi2Real * NX)()
        st = self.f["fmi2GetDerivatives"](self.c, d, NX)
        assert st == OK, (st, self.messages())
        return np.array(d)

    def free(self):
        if self.c:
            self.f["fmi2Terminate"](self.c)
            self.f["fmi2FreeInstance"](self.c)
            self.c = None


def outputs_of(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def parameters(**over):
    """All plant parameters (contract defaults) with overrides, for PlantCore."""
    p = {v.name: v.start for v in INTERFACE.variables if v.causality == "parameter"}
    p.update(over)
    return p


def rotation(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


GENERIC = {"M": 1.7, "g": 9.81, "I[1,1]": 2.0, "I[2,2]": 3.0, "I[3,3]": 4.0, "I[1,2]": 0.3,
           "I[1,3]": -0.2, "I[2,3]": 0.1, "max_substep": 0.01,
           **{f"R0[{i + 1},{j + 1}]": float(rotation((1, -2, 0.5), 0.7)[i, j])
              for i in range(3) for j in range(3)},
           "o0_world[1]": 1.0, "o0_world[2]": -2.0, "o0_world[3]": 3.0,
           "V0_body[1]": 0.4, "V0_body[2]": -0.5, "V0_body[3]": 0.6,
           "Omega0_body[1]": 0.7, "Omega0_body[2]": -0.8, "Omega0_body[3]": 0.9}


# ------------------------------------------------------------------ the contract
def value_of(start, kind):
    """A start attribute as a number (a Boolean's 'true'/'false' as a bool), None if none."""
    if start is None:
        return None
    return start in ("true", "1") if kind == "Boolean" else float(start)
