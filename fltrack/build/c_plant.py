"""Build fmus/c_plant.fmu: the independent C implementation of the plant (plant/quadrotor_c/), an FMI
2.0 FMU with Model Exchange and Co-Simulation in one binary that needs no Python at run time.

``build_c_plant(out_dir)`` compiles ``plant/quadrotor_c/src/*.c`` with gcc against the FMI 2 headers
shipped with fmpy (found through ``fmpy.__file__``, not copied into the repository) and
zips

    modelDescription.xml              plant/quadrotor_c/modelDescription.xml, as written by hand
    binaries/linux64/c_plant.so       gcc -std=c99 -O2 -fPIC -shared -Wall -Wextra -Werror, -lm
    sources/c_plant.c                 the sources (listed in <SourceFiles>), build.txt
    documentation/index.html          a short description

with fixed time stamps and a fixed order, so the same sources and compiler give the same
bytes.  Missing gcc or headers give a :class:`CBuildError` naming what is missing.
"""
import io
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from .. import blocks

C_PLANT = blocks.data_dir("c_plant")
MODEL_IDENTIFIER = "c_plant"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

DOCUMENTATION = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>c_plant</title></head>
<body>
<h1>c_plant</h1>
<p>The rigid-body vehicle of Maithripala &amp; Berg, <i>Robust Tracking Control for
Underactuated Autonomous Vehicles Using Feedback Linearization</i>, eqs. (2)-(5): attitude
R on SO(3) (body to world), position o (world frame), velocity V and angular velocity Omega
(body frame); thrust along body axis 3, body torques, a constant disturbance acceleration
in the world frame and a disturbance angular acceleration in the body frame; gravity along
-z of the world frame.</p>
<p>An independent C99 implementation (no Python needed at run time) of the interface
contract of fltrack's plant (same variable names, units, causalities and start values; its
own value references).  FMI 2.0 Model Exchange (18 continuous states, no event indicators)
and Co-Simulation: a communication step h is integrated in ceil(h/max_substep) equal
substeps of the classical 4th-order Runge-Kutta method, each followed by the projection of
R onto SO(3) (its polar factor).  Invalid parameters, non-finite inputs and a diverging
state are reported through the logger with the variable's name and value and return
fmi2Error.  FMU state get/set/serialize are supported.</p>
<p>See docs/byo_block.md in the fltrack repository.</p>
</body></html>
"""


class CBuildError(RuntimeError):
    """The C plant cannot be built; the message names the missing tool or file."""


def fmi2_header_dir():
    """The folder holding fmi2Functions.h etc. (fmpy's c-code/)."""
    try:
        import fmpy
    except ImportError:  # pragma: no cover - fmpy is a dependency
        raise CBuildError("the FMI 2 headers come with fmpy, which is not installed "
                          "(pip install fmpy)") from None
    folder = Path(fmpy.__file__).parent / "c-code"
    for h in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        if not (folder / h).is_file():
            raise CBuildError(f"FMI 2 header {h} not found in {folder} (fmpy's c-code folder)")
    return folder


def c_sources(src=C_PLANT / "src"):
    """{name: bytes} of the .c and .h files in src (default plant/quadrotor_c/src), sorted by name."""
    src = Path(src)
    files = sorted(p for p in src.iterdir() if p.suffix in (".c", ".h")) if src.is_dir() else []
    if not any(p.suffix == ".c" for p in files):
        raise CBuildError(f"no C sources in {src}")
    return {p.name: p.read_bytes() for p in files}


def compile_shared_library(out_path, cc="gcc", src=C_PLANT / "src"):
    """Compile src/*.c (default: the C plant's) against the FMI 2 headers into out_path (a
    shared library); returns out_path."""
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the C plant needs gcc")
    headers = fmi2_header_dir()
    src = Path(src)
    sources = [str(src / n) for n in c_sources(src) if n.endswith(".c")]
    cmd = [cc, *CFLAGS, f"-I{headers}", f"-I{src}", *sources, "-o", str(out_path), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CBuildError(f"compiling {src} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return Path(out_path)


def zip_bytes(files):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    return buf.getvalue()


def compiler_version(cc="gcc"):
    proc = subprocess.run([cc, "--version"], capture_output=True, text=True)
    return proc.stdout.splitlines()[0].strip() if proc.stdout else cc


def build_notes(cc="gcc"):
    """sources/build.txt: how the binary was made (no machine-specific paths)."""
    return (f"c_plant.so was built with {compiler_version(cc)}:\n\n"
            f"    {cc} {' '.join(CFLAGS)} -I<FMI 2.0 headers> c_plant.c -o c_plant.so -lm\n\n"
            "The FMI 2.0 headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h) "
            "are the standard's; they are not shipped here.\n").encode()


def _unchanged(path, files):
    """True if the FMU at path holds exactly these non-binary files and a binary."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            binary = f"binaries/linux64/{MODEL_IDENTIFIER}.so"
            if names != set(files) | {binary}:
                return False
            return all(zf.read(n) == data for n, data in files.items())
    except (OSError, zipfile.BadZipFile, KeyError):
        return False


def build_c_plant(out_dir, cc="gcc", force=False):
    """Write out_dir/c_plant.fmu; returns its path.  The compiler is not run again when the
    FMU there already holds the same model description, sources, documentation and build
    notes (compiler version and flags), unless force."""
    out_dir = Path(out_dir)
    path = out_dir / "c_plant.fmu"
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the C plant needs gcc")
    fmi2_header_dir()
    md = C_PLANT / "modelDescription.xml"
    if not md.is_file():
        raise CBuildError(f"{md} not found")
    files = {"modelDescription.xml": md.read_bytes(),
             "documentation/index.html": DOCUMENTATION.encode(),
             "sources/build.txt": build_notes(cc)}
    files.update({f"sources/{n}": data for n, data in c_sources().items()})
    if not force and path.is_file() and _unchanged(path, files):
        return path
    with tempfile.TemporaryDirectory(prefix="c_plant_build_") as tmp:
        so = compile_shared_library(Path(tmp) / f"{MODEL_IDENTIFIER}.so", cc)
        files[f"binaries/linux64/{MODEL_IDENTIFIER}.so"] = so.read_bytes()
    data = zip_bytes(files)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")  # unique per process; *.tmp
    tmp.write_bytes(data)
    tmp.replace(path)
    return path


if __name__ == "__main__":  # python -m fltrack.build.c_plant [OUT_DIR]
    import sys
    print(build_c_plant(sys.argv[1] if len(sys.argv) > 1 else blocks.FMU_DIR, force=True))
