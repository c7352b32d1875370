"""What the ``ecos`` command line (ecos_cli.py) and the ecos runner of libcosim_ecos.py both
need: ecospy's bundled programs made executable (the wheel installs them without the
execute bit), and whether an SSP's FMUs need libpython preloaded."""
import importlib.util
import os
import stat
import tempfile
import zipfile
from pathlib import Path


class EcosCliError(RuntimeError):
    pass


def ensure_executable(path, log=lambda line: None):
    """Add the execute bits (where it is readable) to a file installed without them."""
    path = Path(path)
    mode = path.stat().st_mode
    want = mode | ((mode & 0o444) >> 2)        # r -> x for user, group, other
    if mode & stat.S_IXUSR and want == mode:
        return path
    try:
        os.chmod(path, want)
    except OSError as exc:
        raise EcosCliError(f"{path} is not executable and cannot be made so ({exc}): "
                           f"chmod +x it") from None
    log(f"made {path} executable (the wheel installs it without the execute bit)")
    return path


def ecos_program(name="ecos", log=lambda line: None):
    """The path of ecospy's bundled program (ecos, proxyfmu), made executable."""
    spec = importlib.util.find_spec("ecospy")   # found, not imported (that loads libtbb)
    if spec is None or not spec.submodule_search_locations:
        raise EcosCliError("ecospy is not installed (pip install ecospy==0.7.2; "
                           "make test installs it)")
    path = Path(list(spec.submodule_search_locations)[0]) / "binaries" / name
    if not path.is_file():
        raise EcosCliError(f"ecospy has no {path}: not a Linux wheel of ecospy 0.7.2?")
    return ensure_executable(path, log)


def ssp_needs_libpython(path):
    """True if an FMU of the SSP (archive or folder) has a Linux binary that needs libpython
    (fltrack.toolchains.c_host.needs_libpython: Python symbols left undefined)."""
    from .c_host import needs_libpython
    with tempfile.TemporaryDirectory(prefix="fltrack-ssp-bin-") as tmp:
        fmus = (sorted(Path(path).rglob("*.fmu")) if Path(path).is_dir() else [])
        if not fmus:
            with zipfile.ZipFile(path) as zf:
                for name in zf.namelist():
                    if name.endswith(".fmu"):
                        out = Path(tmp) / f"{len(fmus)}.fmu"
                        out.write_bytes(zf.read(name))
                        fmus.append(out)
        for k, fmu in enumerate(fmus):
            with zipfile.ZipFile(fmu) as zf:
                for name in zf.namelist():
                    if name.startswith("binaries/linux64/") and name.endswith(".so"):
                        so = Path(tmp) / f"{k}.so"
                        so.write_bytes(zf.read(name))
                        if needs_libpython(so):
                            return True
    return False
