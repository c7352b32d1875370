"""One FMI 3.0 instance (CS or ME) through fmpy with every log message kept (:class:`Inst3`),
and fmpy calls with their stdout warnings silenced (:func:`quiet`): the FMI 3 tests'
helpers (fltrack/tests/test_fmi3*.py)."""
from contextlib import redirect_stdout
from io import StringIO

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Float64


class Inst3:
    """One FMI 3 instance (CS or ME) through fmpy, every log message kept."""

    _unzipped = {}

    def __init__(self, path, name="inst", me=False):
        path = str(path)
        self.md = read_model_description(path)
        if path not in Inst3._unzipped:
            Inst3._unzipped[path] = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.me = me
        cls, iface = (FMU3Model, self.md.modelExchange) if me else (FMU3Slave, self.md.coSimulation)
        self.fmu = cls(guid=self.md.guid, unzipDirectory=Inst3._unzipped[path],
                       modelIdentifier=iface.modelIdentifier, instanceName=name)
        self.messages = []
        self.fmu.instantiate(loggingOn=True, logMessage=self._log)
        self.nx = self.md.numberOfContinuousStates
        self.t = 0.0

    def _log(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self):
        return [m for s, _, m in self.messages if s >= 3]

    def set(self, values):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Float64":
                self.fmu.setFloat64([v.valueReference], [value])
            elif v.type == "Int32":
                self.fmu.setInt32([v.valueReference], [int(value)])
            else:
                self.fmu.setBoolean([v.valueReference], [bool(value)])

    def get(self, *names):
        return self.fmu.getFloat64([self.vars[n].valueReference for n in names])

    def init(self, params=(), start=0.0):
        """Parameters, initialization; for ME also the event update (returns its
        terminateSimulation) and continuous-time mode."""
        self.set(dict(params))
        self.fmu.enterInitializationMode(startTime=start)
        self.fmu.exitInitializationMode()
        self.t = start
        if self.me:
            terminate = self.fmu.updateDiscreteStates()[1]
            self.fmu.enterContinuousTimeMode()
            return terminate
        return False

    def step(self, h):
        self.fmu.doStep(self.t, h)
        self.t += h

    def x(self):
        buf = (fmi3Float64 * self.nx)()
        self.fmu.getContinuousStates(buf, self.nx)
        return list(buf)

    def set_x(self, x):
        self.fmu.setContinuousStates((fmi3Float64 * self.nx)(*x), self.nx)

    def dx(self):
        buf = (fmi3Float64 * self.nx)()
        self.fmu.getContinuousStateDerivatives(buf, self.nx)
        return list(buf)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def quiet(fn, *args, **kwargs):
    with redirect_stdout(StringIO()):  # fmpy warns about inputs left at their start values
        return fn(*args, **kwargs)
