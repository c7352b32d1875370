"""A Model Exchange FMU stepped by the co-simulation master (:class:`MeCsInstance`), with the
scipy solver of its own that integrates it over each communication step
(:class:`SolverOptions`)."""
import math
from dataclasses import dataclass

import numpy as np

from .errors import MasterError, Terminated, suggest
from .exchange import ExchangePlan
from .experiment import MeExperiment
from .me_instance import MeInstance
from .me_engine import MeEngine


#: the keys of a [components.<name>] table (fltrack.studies.scenario)
COMPONENT_OPTIONS = ("interface", "isolate", "call_timeout", "method", "rtol", "atol",
                     "max_step", "jacobian")


def check_component_options(name, opts):
    """MasterError for a component option that is none (a typo), before the CS/ME checks."""
    unknown = sorted(set(opts) - set(COMPONENT_OPTIONS))
    if unknown:
        raise MasterError(f"component '{name}': unknown option(s) {unknown}"
                          f"{suggest(unknown[0], COMPONENT_OPTIONS)} ([components.{name}] "
                          f"takes {', '.join(COMPONENT_OPTIONS)})", component=name)


@dataclass
class SolverOptions:
    """The integrator of an ME FMU wrapped for co-simulation: a scipy solver (METHODS), its
    tolerances and largest step."""
    method: str = "DOP853"
    rtol: float = 1e-8
    atol: float = 1e-8
    max_step: float = math.inf
    #: the Jacobian of an implicit method (jacobian.JACOBIANS): "auto" is the FMU's
    #: directional derivatives where it provides them
    jacobian: str = "auto"

    def check(self, name):
        try:
            MeExperiment(0.0, 1.0, 1.0, self.method, self.rtol, self.atol, self.max_step,
                         self.jacobian).check()
        except MasterError as exc:
            raise MasterError(f"component '{name}': {str(exc).replace('experiment: ', '')}",
                              component=name) from None
        return self


class MeCsInstance(MeEngine):
    """A Model Exchange FMU (FMI 2.0 or 3.0) stepped by the co-simulation master: the
    inputs set at a communication point are held over the step, and the FMU is integrated
    from t to t + h by a scipy solver of its own (:class:`SolverOptions`) with time, step and
    state events handled as the coupled ME master handles them (MeEngine.advance).  When
    its inputs change at a communication point and the FMU has event indicators or has
    announced a time event, or a discrete input changed (set in Event Mode only), the event
    iteration runs there first (a change of a held input is a discontinuity).  The CS
    instance protocol of fltrack.master.instances."""

    def __init__(self, name, path, info, unzipdir, logger, options: SolverOptions | None = None):
        from .wiring import Coupling
        self.name, self.path, self.info, self.logger = name, path, info, logger
        self.options = (options or SolverOptions()).check(name)
        self.inst = MeInstance(name, path, info, unzipdir, logger)
        self._insts = [self.inst]
        self.instances = {name: self.inst}
        # the engine's own (empty) wiring: the co-simulation master sets the inputs
        self._plan = ExchangePlan(Coupling([name], {name: []}, {name: []}, [], {}))
        self._reset_engine()
        self._dinsts = []           # the inputs are held over a step: none changes inside
        self._x = None
        self._t_event = None
        self._dirty = False

    # the engine's exchange: time and states only (no connections inside)
    def _exchange(self, t, X, update=None):
        if X is not None:
            self.inst.set_time_states(t, X)
        if update is not None:
            update(self.inst)

    def instantiate(self):
        self.inst.instantiate()

    def setup(self, start, stop):
        self._start, self._stop, self.t = start, stop, start

    def set_parameters(self, params):
        self.inst.set_values({var: p.value for var, p in params.items()})

    def configure(self, inputs, outputs):
        self._io = (list(inputs), list(outputs))

    def enter_init(self):
        self.inst.enter_init(self._start, self._stop, self.options.rtol)
        self.inst.configure(*self._io)
        self._ins = [self.inst.u]
        self._zinsts = [self.inst] if self.inst.nz else []
        self._slices = [slice(0, self.inst.nx)]

    def exit_init(self):
        self.inst.exit_init()
        self._t_event = self._events(self._start)
        self.inst.enter_continuous()
        self._x = self.inst.states()
        self._dirty = False

    def set_inputs(self, values, t):
        u = self.inst.u
        if list(u[:self.inst.n_in]) != list(values):
            u[:self.inst.n_in] = values
            self._dirty = True
            self.inst.set_inputs(t)

    def get_outputs(self, t):
        return self.inst.get_outputs(t)

    def do_step(self, t, h):
        inst = self.inst
        if (self._dirty and (inst.nz or self._t_event is not None)) or inst.discrete_pending():
            # a held input changed: an event at t (a discrete input is set in Event Mode only)
            inst.enter_event()
            inst.set_inputs(t)
            self._t_event = self._events(t)
            inst.enter_continuous()
            self._x = inst.states()
        self._dirty = False
        try:
            t_end, self._x, self._t_event = self.advance(t, self._x, self._t_event, t + h,
                                                         self.options)
        except Terminated:
            raise
        except MasterError as exc:
            if exc.component is None:   # the solver's own failure: say whose
                raise MasterError(f"component '{self.name}' (Model Exchange, integrated by the "
                                  f"master): {exc}", component=self.name, time=exc.time) from None
            raise
        self.inst.set_time_states(t + h, self._x)
        self.t = t + h

    def save_state(self):
        if self.inst.nz or self._t_event is not None:
            raise MasterError(f"component '{self.name}': the adaptive step cannot save the state "
                              "of a Model Exchange FMU with events (discrete states)",
                              component=self.name)
        return (np.array(self._x), self.t, list(self.inst.u[:self.inst.n_in]))

    def restore_state(self, state):
        x, t, u = state
        self._x, self.t = np.array(x), t
        self.inst.u[:self.inst.n_in] = u
        self.inst.set_inputs(t)
        self.inst.set_time_states(t, self._x)

    def free_state(self, state):
        pass

    def close(self):
        self.inst.close()
