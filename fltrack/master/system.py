"""Loading a system for a master: the SSP system file with its parameter sets, the model
information of every component, the unpacked FMUs."""
from collections.abc import Iterable
from pathlib import Path

from ..ssp import SspError, SystemDef, component_parameters, read_system
from .errors import MasterError
from .model_info import ModelInfo, model_info_from_fmu


def read_with_parameters(system: str | Path | SystemDef,
                         parameter_sets: Iterable[dict] = ()) -> tuple[SystemDef, dict]:
    """(SystemDef, {component: {variable: Parameter}}) of a system file or SystemDef and
    extra parameter sets, SSP errors as MasterError."""
    try:
        sysdef = system if not isinstance(system, (str, Path)) else read_system(system)
        return sysdef, component_parameters(sysdef, parameter_sets)
    except SspError as exc:
        raise MasterError(str(exc)) from None


def unpack(system: SystemDef) -> dict[Path, str]:
    """{FMU path: unpacked folder} of a system's components (each FMU once)."""
    from fmpy import extract
    unzipped = {}
    for comp in system.components:
        if comp.path not in unzipped:
            try:
                unzipped[comp.path] = extract(str(comp.path))
            except Exception as exc:
                raise MasterError(f"component '{comp.name}': cannot unpack {comp.path}: {exc}",
                                  component=comp.name) from None
    return unzipped


def model_infos(system: SystemDef) -> dict[str, ModelInfo]:
    """{component: ModelInfo} read from each component's FMU (errors name the component)."""
    infos = {}
    for comp in system.components:
        try:
            infos[comp.name] = model_info_from_fmu(comp.path)
        except MasterError as exc:
            raise MasterError(f"{comp.origin}: component '{comp.name}': {exc}",
                              component=comp.name) from None
    return infos
