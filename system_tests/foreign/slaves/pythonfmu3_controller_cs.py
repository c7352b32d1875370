"""The paper's tracking controller (paper_controller.py) as an FMI 3.0 Co-Simulation slave for
pythonfmu3's own builder (exporters.build_pythonfmu3_controller_cs): no units, no
dependencies.  Its variables are the frozen interface's (paper_interface.CONTROLLER) and the
independent variable `time`, which FMI 3 requires and pythonfmu3 does not add by itself.  The
torques depend on the inputs at the same instant: they are recomputed when read after an input
was set, and answered in initialization mode from the initial state."""
from pythonfmu3 import (Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3StepResult, Fmi3Variability,
                        Float64)

from pythonfmu3_controller_cs_lib.paper_controller import TrackingController
from pythonfmu3_controller_cs_lib.paper_interface import CONTROLLER, names, starts

PARAMETERS, INPUTS, OUTPUTS = (names(CONTROLLER, c) for c in ("parameter", "input", "output"))


class Pythonfmu3ControllerCs(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "pythonfmu3_controller_cs"      # the modelIdentifier and file name
        self.author = "fltrack system_tests/foreign (paper_controller.py)"
        self.description = "Maithripala & Berg's tracking controller, eqs. (21)-(25)"
        self.values = dict(starts(CONTROLLER), **{n: 0.0 for n in OUTPUTS})
        self.law = None
        self.time = 0.0
        self.stale = True
        self.failed = None
        for name, causality, variability, _, _, _ in CONTROLLER:
            kw = dict(causality=getattr(Fmi3Causality, causality),
                      getter=self._getter(name, causality))
            if causality == "parameter":
                kw["variability"] = getattr(Fmi3Variability, variability)
            if causality != "output":
                kw["setter"] = self._setter(name)
            self.register_variable(Float64(name, **kw))
        # FMI 3 requires exactly one independent variable; after the table, so the value
        # references 0..N-1 are the frozen rows'
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       getter=lambda: self.time))

    def _getter(self, name, causality):
        if causality != "output":
            return lambda: self.values[name]

        def get_():
            if self.law is None:
                try:     # initialization mode: the commands of the initial state
                    law = TrackingController({n: self.values[n] for n in PARAMETERS})
                    self.values.update(zip(OUTPUTS, law.commands([self.values[n]
                                                                  for n in INPUTS])))
                except ValueError:
                    pass
            elif self.stale and self.failed is None:
                self._publish()
            return self.values[name]
        return get_

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
            self.stale = True
        return set_

    def _publish(self):
        try:
            self.values.update(zip(OUTPUTS, self.law.commands([self.values[n] for n in INPUTS])))
        except ValueError as exc:
            self.failed = f"paper controller: {exc}"
            self.log(self.failed, Fmi3Status.error)
        self.stale = False

    def exit_initialization_mode(self):
        try:
            self.law = TrackingController({n: self.values[n] for n in PARAMETERS})
        except ValueError as exc:
            self.failed = f"paper controller: {exc}"
            self.log(self.failed, Fmi3Status.error)
            return
        self.stale = True

    def do_step(self, current_time, step_size):
        if self.law is None or self.failed is not None:
            self.log(self.failed or "paper controller: doStep without a valid initialization",
                     Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error, terminateSimulation=True)
        try:
            self.law.step(step_size, [self.values[n] for n in INPUTS])
        except ValueError as exc:
            self.failed = f"paper controller at t = {current_time:.6g} s: {exc}"
            self.log(self.failed, Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error, terminateSimulation=True)
        self.time = current_time + step_size
        self.stale = True
        return Fmi3StepResult(status=Fmi3Status.ok)
