"""The masters: what loads a system of FMUs and runs it.

One module a concern:

* ``errors``          MasterError, the one error type (Terminated: an FMU ended the run)
* ``model_info``      what a master knows of a model (variables, dependencies) from its
                      modelDescription.xml or an interface table
* ``wiring``          the wiring check of a system against its models, the feedthrough order
* ``exchange``        the exchange step: outputs to inputs in feedthrough order (every master)
* ``fmi_log``         the FMI log callbacks and status codes
* ``instances``       the co-simulation instances (an FMI 2 CS FMU, an in-process core)
* ``isolation``       an FMU in a worker process of its own (``worker`` is that process)
* ``system``          loading a system file with its parameter sets
* ``experiment``      experiments, results, progress
* ``cosim``           the co-simulation master (Gauss-Seidel / Jacobi, fixed or adaptive step)
* ``model_exchange``  the coupled model-exchange master (one scipy solver, events)
* ``monolithic``      the monolithic solution of the in-process cores (the reference)

The names below are the public API; import them from ``fltrack.master``.
"""
from .cosim import CoSimulation, run_system
from .errors import MasterError, Terminated
from .experiment import ALGORITHMS, METHODS, Experiment, MeExperiment, Result
from .model_exchange import ModelExchange, run_model_exchange

__all__ = ["ALGORITHMS", "METHODS", "CoSimulation", "Experiment", "MasterError", "MeExperiment",
           "ModelExchange", "Result", "Terminated", "run_model_exchange", "run_system"]
