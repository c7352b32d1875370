"""Loading a system for a master: the SSP system file with its parameter sets, the model
information of every component, the unpacked FMUs."""
import atexit
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..ssp import SspError, SystemDef, component_parameters, read_system
from .errors import MasterError
from .interrupts import on_second
from .model_info import ModelInfo, model_info_from_fmu, unsupported


def read_with_parameters(system: str | Path | SystemDef, parameter_sets: Iterable[dict] = (),
                         allow_external=False) -> tuple[SystemDef, dict]:
    """(SystemDef, {component: {variable: Parameter}}) of a system file or SystemDef and
    extra parameter sets, SSP errors as MasterError.  allow_external: see
    :func:`fltrack.ssp.read_system` (a SystemDef is taken as it is)."""
    try:
        sysdef = (system if not isinstance(system, (str, Path))
                  else read_system(system, allow_external=allow_external))
        return sysdef, component_parameters(sysdef, parameter_sets)
    except SspError as exc:
        raise MasterError(str(exc)) from None


#: folders unpack() made that are not removed yet (removed at the latest at exit)
_UNPACKED = set()


def unpack(system: SystemDef) -> dict[Path, str]:
    """{FMU path: unpacked folder} of a system's components (each FMU once), in fresh
    temporary folders: remove them with :func:`remove_unpacked` once the instances are
    freed (what is left is removed at exit)."""
    from fmpy import extract
    unzipped = {}
    for comp in system.components:
        if comp.path not in unzipped:
            folder = tempfile.mkdtemp(prefix="fltrack-fmu-")
            _UNPACKED.add(folder)
            unzipped[comp.path] = folder
            try:
                extract(str(comp.path), unzipdir=folder, include=_needed(comp.path))
            except Exception as exc:
                remove_unpacked(unzipped.values())
                raise MasterError(f"component '{comp.name}': cannot unpack {comp.path}: {exc}",
                                  component=comp.name) from None
    return unzipped


def _needed(path):
    """The filter of the archive members a run on this machine uses, or None (all): where
    the FMU has a binary for this platform (FMI 2 'linux64', FMI 3 'x86_64-linux', ...), its
    C sources and the other platforms' binaries (a portable FMU carries several, ~3 MB for
    the compiled exosystem) are not unpacked."""
    import zipfile

    import fmpy
    mine = {f"binaries/{fmpy.platform}/", f"binaries/{fmpy.platform_tuple}/"}
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except (OSError, zipfile.BadZipFile):
        return None   # fmpy's extract says what is wrong with it
    if not any(n.startswith(p) and not n.endswith("/") for n in names for p in mine):
        return None
    return lambda n: not (n.startswith("sources/")
                          or (n.startswith("binaries/") and not any(n.startswith(p) for p in mine)))


def remove_unpacked(folders: Iterable[str]):
    """Remove folders made by unpack() (after the instances using them are freed)."""
    for folder in list(folders):
        shutil.rmtree(folder, ignore_errors=True)
        _UNPACKED.discard(folder)


atexit.register(lambda: remove_unpacked(_UNPACKED))


def _remove_unpacked_now(say):
    """The second signal's cleanup (fltrack.master.interrupts): the FMUs are not freed, their
    unpacked folders are removed all the same (a loaded library stays mapped)."""
    if _UNPACKED:
        say(f"  removing {len(_UNPACKED)} unpacked FMU folder(s) "
            f"({', '.join(sorted(_UNPACKED))})")
        remove_unpacked(_UNPACKED)
    else:   # the run had freed its FMUs before this signal came
        say("  removing the unpacked FMU folders: none left (the FMUs were freed already)")


on_second(_remove_unpacked_now)


def model_infos(system: SystemDef) -> dict[str, ModelInfo]:
    """{component: ModelInfo} read from each component's FMU (errors name the component)."""
    infos, read = {}, {}
    for comp in system.components:
        try:
            if comp.path not in read:   # many components of one FMU: read it once
                read[comp.path] = model_info_from_fmu(comp.path)
                why = unsupported(read[comp.path])
                if why:
                    raise MasterError(f"{comp.path} {why}")
            infos[comp.name] = read[comp.path]
        except MasterError as exc:
            raise MasterError(f"{comp.origin}: component '{comp.name}': {exc}",
                              component=comp.name) from None
    return infos
