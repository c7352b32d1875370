"""The paper's tracking controller (paper_controller.py) as an FMI 2.0 Co-Simulation slave for
pythonfmu's own builder (exporters.build_pythonfmu_controller_cs), with the builder's
defaults: no units, no dependencies.  Its variables are the frozen interface's
(paper_interface.CONTROLLER), nothing else.  The torques depend on the inputs at the same
instant: they are recomputed when read after an input was set."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

from pythonfmu_controller_cs_lib.paper_controller import TrackingController
from pythonfmu_controller_cs_lib.paper_interface import CONTROLLER, names, starts

PARAMETERS, INPUTS, OUTPUTS = (names(CONTROLLER, c) for c in ("parameter", "input", "output"))


class PythonfmuControllerCs(Fmi2Slave):
    author = "fltrack system_tests/foreign (paper_controller.py)"
    description = "Maithripala & Berg's tracking controller, eqs. (21)-(25)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "pythonfmu_controller_cs"      # the modelIdentifier and file name
        self.values = dict(starts(CONTROLLER), **{n: 0.0 for n in OUTPUTS})
        self.law = None
        self.stale = True
        self.failed = None
        for name, causality, variability, _, _, _ in CONTROLLER:
            kw = dict(causality=getattr(Fmi2Causality, causality), getter=self._getter(name,
                                                                                    causality))
            if causality == "parameter":
                kw["variability"] = getattr(Fmi2Variability, variability)
            if causality != "output":
                kw["setter"] = self._setter(name)
            self.register_variable(Real(name, **kw))

    def _getter(self, name, causality):
        if causality != "output":
            return lambda: self.values[name]

        def get_():
            if self.law is None:
                # initialization mode: the commands of the initial state the parameters give
                # for the inputs as they are now (a master reads them before
                # exitInitializationMode); parameters the law refuses leave the outputs as
                # they are (exitInitializationMode then says why)
                try:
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
            self.log(self.failed, Fmi2Status.error)
        self.stale = False

    def exit_initialization_mode(self):
        try:
            self.law = TrackingController({n: self.values[n] for n in PARAMETERS})
        except ValueError as exc:
            self.failed = f"paper controller: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return False
        self.stale = True
        return True

    def do_step(self, current_time, step_size):
        if self.law is None or self.failed is not None:
            self.log(self.failed or "paper controller: doStep without a valid initialization",
                     Fmi2Status.error)
            return False
        try:
            self.law.step(step_size, [self.values[n] for n in INPUTS])
        except ValueError as exc:
            self.failed = f"paper controller at t = {current_time:.6g} s: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return False
        self.stale = True
        return True
