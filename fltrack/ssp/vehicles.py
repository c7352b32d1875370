"""The vehicle table: which plant and controller blocks make one vehicle class's loop, and
how they are wired to each other and to the exosystem.

Every vehicle loop has the same three components -- ``plant``, ``exosystem``,
``controller`` -- and the same three kinds of connections (Maithripala & Berg, Fig. 1):

* the plant's measured outputs to the controller inputs of the same group names
  (:attr:`Vehicle.measurements`),
* the exosystem's target groups to the controller (:attr:`Vehicle.target`): the exosystem's
  are 3-vectors; a planar controller's inputs of the same group have 2 elements and read
  the first two (:func:`wire` connects by element index),
* the controller's commands to the plant inputs of the same names (:attr:`Vehicle.commands`).

A new vehicle class is two blocks (fltrack/blocks.py) and its own module
``fltrack/ssp/<vehicle>.py`` for its values and cases, which registers its :class:`Vehicle`
entry (vehicle_base.register: the generic code in vehicle_base.py never imports a vehicle
module), and its name at the end of :data:`ORDER` here; ``fltrack systems`` writes
``scenarios/<vehicle>/`` for every entry (:func:`write_vehicle`).  docs/vehicles.md
describes the classes.
"""
from pathlib import Path

from .. import blocks
# the vehicle modules register their vehicles (vehicle_base.register) when imported
from . import hovercraft, pvtol, quadrotor, rigidbody, unicycle  # noqa: F401
from .sets import FMU_SETS
# the shared base, re-exported: the public names of the vehicle table's module
from .vehicle_base import (COMPONENTS, REGISTRY, TARGET, Registered, Vehicle,  # noqa: F401
                           bound, component_values, connectors_of, declared, loop_connections,
                           optional_used, parameters_of, register, registered, typed,
                           vector_values, vehicle_cases, vehicle_files, vehicle_system,
                           vehicle_systems, wire, write_vehicle, write_vehicle_scenarios)

#: the vehicle classes in the order they are generated and documented; a new class adds its
#: name at the end (its module registers the entry)
ORDER = ("quadrotor", "pvtol", "hovercraft", "unicycle", "rigidbody")


# ------------------------------------------------------------------ the table
def _table():
    """The vehicles, in the order they are generated and documented (:data:`ORDER`), as
    their modules registered them."""
    return {name: REGISTRY[name].vehicle for name in ORDER}


_VEHICLES = None


def __getattr__(name):
    # VEHICLES is built on first use (PEP 562): see _table
    global _VEHICLES
    if name == "VEHICLES":
        if _VEHICLES is None:
            _VEHICLES = _table()
        return _VEHICLES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def vehicle(name):
    """The vehicle called name, or a KeyError naming the known ones."""
    table = __getattr__("VEHICLES")
    try:
        return table[name]
    except KeyError:
        raise KeyError(f"unknown vehicle {name!r}; the vehicles are {', '.join(table)}") from None


def write_vehicles(out, fmu_dir="../../fmus", fmu_sets=FMU_SETS, source_dir=None):
    """``fltrack systems``: every vehicle's folder out/<vehicle>/ (its module's cases) and
    the set twins of the scenarios on it; returns the paths."""
    out = Path(out)
    paths = []
    for v in __getattr__("VEHICLES").values():
        paths += write_vehicle(out / v.name, v, vehicle_cases(v), fmu_dir, fmu_sets)
        paths += write_vehicle_scenarios(out, v, source_dir or blocks.SCENARIO_DIR, fmu_sets)
    return paths
