"""Which FMU a component of a system loads, decided in one place (used by run, verify,
convergence, linearize and the sweeps):

* is it fltrack's own (:func:`is_fltrack_model`: it has an in-process core,
  fltrack.master.instances.core_for), and if not, which fltrack block's contract it
  implements (:func:`contract_twin`);
* the monolithic reference of the cores: a foreign FMU replaced by fltrack's FMU of the same
  contract (:func:`core_system`, :func:`missing_core`);
* coupled model exchange: a CS-only component replaced by its ME variant, fltrack's FMI 3.0
  FMU ``fmi3/<file>`` beside it (:func:`me_variant`, :func:`me_twin`, :func:`missing_me`);
* the FMU set (Python / compiled) of a scenario: its generated twin scenario
  (:func:`set_twin`, fltrack/ssp/sets.py)."""
from copy import deepcopy
from pathlib import Path

from .. import blocks
from ..ssp import read_system
from ..ssp.sets import FMU_SETS, PYTHON, scenario_in_set
from .errors import MasterError
from .instances import core_for
from .model_info import model_info_from_fmu, model_info_from_interface, unsupported
from .units import UnitError, conversion


def contract_twin(path):
    """The name of the fltrack block whose interface contract an FMU implements (the
    variables of its core contract, Interface.core, with the same names and causalities;
    units the same by definition, or not declared by the FMU; optional extensions may be
    absent: at their defaults they are inert), or None."""
    info = model_info_from_fmu(path)
    for block in blocks.BLOCKS:
        want = model_info_from_interface(block.interface).variables
        core = [v.name for v in block.interface.core]
        if all(n in info.variables and info.variables[n].causality == want[n].causality
               and _same_unit(info.variables[n].unit_def, want[n].unit_def) for n in core):
            return block.name
    return None


def _same_unit(have, want):
    """The FMU's unit is the contract's by definition, or the FMU declares none."""
    if have is None or not have.defined:
        return True
    try:
        return conversion(have, want)[0].identity
    except UnitError:
        return False


def is_fltrack_model(path):
    """True if the FMU is one of fltrack's models (it has an in-process core)."""
    try:
        core_for(path)
        return True
    except MasterError:
        return False


def missing_core(system):
    """Why the monolithic solution of a system's cores cannot be built (the first component
    that is not one of fltrack's models and implements no fltrack block's contract), or None."""
    system = read_system(system) if isinstance(system, (str, Path)) else system
    for comp in system.components:
        if not is_fltrack_model(comp.path) and contract_twin(comp.path) is None:
            return (f"component '{comp.name}' ({Path(comp.path).name}) is not one of fltrack's "
                    "models and implements no fltrack block's contract (variable names, "
                    "causalities and units), so it has no in-process model core")
    return None


def core_system(system, notes=None):
    """A copy of the system in which a component that is not one of fltrack's models (a
    plant from another tool) is replaced by fltrack's model of the same contract, so that
    the monolithic reference of the cores can be built; None if some component has no twin
    (missing_core() says which)."""
    from copy import deepcopy
    system = read_system(system) if isinstance(system, (str, Path)) else deepcopy(system)
    for comp in system.components:
        if is_fltrack_model(comp.path):
            continue
        block = contract_twin(comp.path)
        if block is None:
            return None
        twin = blocks.FMU_DIR / f"{block}.fmu"
        if notes is not None:
            notes.append(f"{comp.name}: {Path(comp.path).name} is not an fltrack model; its "
                         f"contract is fltrack_{block}'s, so the reference uses that core")
        comp.path = twin
    return system


def me_twin(path):
    """The ME variant standing in for a CS-only FMU: for one of fltrack's FMUs, its FMI 3.0
    FMU ``fmi3/<file>`` beside it (which may not be built yet); None for anyone else's FMU."""
    if not is_fltrack_model(path):
        return None
    return Path(path).parent / "fmi3" / Path(path).name


def missing_me(system):
    """Why the coupled-ME reference cannot be built -- the first component that has no Model
    Exchange interface and is not one of fltrack's FMUs (so has no ME twin) -- or None."""
    system = read_system(system) if isinstance(system, (str, Path)) else system
    for comp in system.components:
        info = model_info_from_fmu(comp.path)
        if not info.can_me and me_twin(comp.path) is None:
            return (f"component '{comp.name}' ({Path(comp.path).name}, FMI {info.fmi_version}) "
                    "has no Model Exchange interface and is not one of fltrack's FMUs, so "
                    "there is no ME variant to stand in for it")
    return None


def me_variant(system, notes=None):
    """A copy of the system whose components all have Model Exchange (see module doc)."""
    system = read_system(system) if isinstance(system, (str, Path)) else deepcopy(system)
    for comp in system.components:
        info = model_info_from_fmu(comp.path)
        why = unsupported(info)
        if why:
            raise MasterError(f"component '{comp.name}': {comp.path} {why}", component=comp.name)
        if info.can_me:
            continue
        alt = me_twin(comp.path)
        if alt is None:
            raise MasterError(f"component '{comp.name}': {comp.path} (FMI {info.fmi_version}) has "
                              "Co-Simulation only and is not one of fltrack's FMUs, so there is "
                              "no Model Exchange variant to stand in for it; the coupled ME "
                              "master needs ME for every component ('fltrack verify' then uses "
                              "the Richardson extrapolation of the co-simulation)",
                              component=comp.name)
        if not alt.is_file():
            raise MasterError(f"component '{comp.name}': {comp.path} has no Model Exchange "
                              f"interface and there is no {alt} (run 'fltrack build')",
                              component=comp.name)
        alt_info = model_info_from_fmu(alt)
        if not alt_info.can_me:
            raise MasterError(f"component '{comp.name}': {alt} has no Model Exchange interface",
                              component=comp.name)
        if notes is not None:
            notes.append(f"{comp.name}: {comp.path} (FMI {info.fmi_version}, CS only) -> {alt} "
                         f"(FMI {alt_info.fmi_version}, ME)")
        comp.path = alt
    return system


def set_twin(spath, fmu_set):
    """The scenario file of the chosen FMU set (fltrack/ssp/sets.py): the generated twin
    beside it (case_iii -> case_iii_compiled, and back); spath itself for fmu_set None.
    Whether the twin exists is the caller's to check."""
    stem = spath.stem
    if fmu_set is None:
        return spath
    base = stem
    for other in FMU_SETS:
        if other != PYTHON and stem.endswith(f"_{other}"):
            base = stem.removesuffix(f"_{other}")
    return Path(scenario_in_set(spath.with_name(f"{base}.toml"), fmu_set))
