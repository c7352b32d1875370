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
* ``cosim``           the co-simulation master (Gauss-Seidel / Jacobi, fixed or adaptive step;
                      ``adaptive``: the adaptive step; ``stepping``: its hot path)
* ``model_exchange``  the coupled model-exchange master (one scipy solver, events;
                      ``me_instance``: one ME FMU's calls, by the FMI state machine)
* ``monolithic``      the monolithic solution of the in-process cores (the reference)

The names below are the public API; import them from ``fltrack.master``.
"""
import importlib

#: the public names and their modules: each module loads when one of its names is first used
#: (``from fltrack.master import MasterError`` loads no numpy, scipy or fmpy: a quick start)
_WHERE = {"CoSimulation": "cosim", "run_system": "cosim", "MasterError": "errors",
          "Terminated": "errors", "ALGORITHMS": "experiment", "METHODS": "experiment",
          "Experiment": "experiment", "MeExperiment": "experiment", "Result": "experiment",
          "ModelExchange": "model_exchange", "run_model_exchange": "model_exchange"}

__all__ = ["ALGORITHMS", "METHODS", "CoSimulation", "Experiment", "MasterError", "MeExperiment",
           "ModelExchange", "Result", "Terminated", "run_model_exchange", "run_system"]


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
