"""The paper's quadrotor (paper_plant.py) as an FMI 2.0 Co-Simulation slave for pythonfmu's
own builder (exporters.build_pythonfmu_plant_cs), with the builder's defaults: no units, no
dependencies.  Its variables are the frozen interface's (paper_interface.PLANT), nothing else.
The builder bundles the package LIB (paper_interface.py, paper_plant.py) beside this file."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

from pythonfmu_plant_cs_lib.paper_interface import PLANT, names, starts
from pythonfmu_plant_cs_lib.paper_plant import Quadrotor, outputs

PARAMETERS, INPUTS, OUTPUTS = (names(PLANT, c) for c in ("parameter", "input", "output"))
#: the parameters of the initial state, in paper_plant's state order (R, o, V, Omega)
INITIAL = ([f"R0[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
           + [f"{v}[{k}]" for v in ("o0_world", "V0_body", "Omega0_body") for k in (1, 2, 3)])


class PythonfmuPlantCs(Fmi2Slave):
    author = "fltrack system_tests/foreign (paper_plant.py)"
    description = "Maithripala & Berg's quadrotor, eqs. (2)-(5): RK4 + polar re-orthonormalization"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "pythonfmu_plant_cs"      # the modelIdentifier and file name
        self.values = dict(starts(PLANT), **{n: 0.0 for n in OUTPUTS})
        self.plant = None
        for name, causality, variability, _, _, _ in PLANT:
            kw = dict(causality=getattr(Fmi2Causality, causality), getter=self._getter(name))
            if causality == "parameter":
                kw["variability"] = getattr(Fmi2Variability, variability)
            if causality != "output":
                kw["setter"] = self._setter(name)
            self.register_variable(Real(name, **kw))

    def _getter(self, name):
        if name not in OUTPUTS:
            return lambda: self.values[name]

        def get_():
            if self.plant is None:
                # initialization mode: the outputs of the initial state the parameters give
                # (a master reads them before exitInitializationMode)
                self.values.update(zip(OUTPUTS, outputs([self.values[n] for n in INITIAL])))
            return self.values[name]
        return get_

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
        return set_

    def _publish(self):
        self.values.update(zip(OUTPUTS, self.plant.outputs()))

    def exit_initialization_mode(self):
        try:
            self.plant = Quadrotor({n: self.values[n] for n in PARAMETERS})
        except ValueError as exc:
            self.log(f"paper plant: {exc}", Fmi2Status.error)
            return False
        self._publish()
        return True

    def do_step(self, current_time, step_size):
        if self.plant is None:
            self.log("paper plant: doStep without a valid initialization", Fmi2Status.error)
            return False
        try:
            self.plant.step(step_size, [self.values[n] for n in INPUTS])
        except ValueError as exc:
            self.log(f"paper plant at t = {current_time:.6g} s: {exc}", Fmi2Status.error)
            return False
        self._publish()
        return True
