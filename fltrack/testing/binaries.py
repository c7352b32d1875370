"""Tests of FMU binaries: fixtures built from C sources, valgrind runs, the shared libraries a
binary needs, and FMUs cut down to a block's core contract."""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path


#: valgrind is missing and not required (under FLTRACK_REQUIRE_ALL=1, .ci/run, it is)
VALGRIND_MISSING = shutil.which("valgrind") is None and not os.environ.get("FLTRACK_REQUIRE_ALL")


def exit_errors_under_valgrind(fmu, binary_name, original, probe, folder, timeout=600):
    """(errors with the binary as shipped, errors with fmu's own): valgrind's reports inside
    finalizePythonInterpreter when the Python script probe (source text; it gets the FMU's
    path as argv[1]) runs on a copy of fmu whose binary_name holds original, then on fmu."""
    assert shutil.which("valgrind"), "valgrind is required here (FLTRACK_REQUIRE_ALL)"
    folder = Path(folder)
    script = folder / "probe.py"
    script.write_text(probe)
    unpatched = folder / "unpatched.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(unpatched, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, original if item.filename == binary_name else src.read(item))

    def errors_at_exit(path):
        r = subprocess.run(["valgrind", "--error-limit=no", sys.executable, str(script), str(path)],
                           capture_output=True, text=True, timeout=timeout)
        assert r.returncode == 0, r.stderr[-2000:]
        return r.stderr.count("finalizePythonInterpreter")

    return errors_at_exit(unpatched), errors_at_exit(fmu)


def build_fixture(src, folder, fmi3=False):
    """A test fixture FMU from C sources: src/*.c compiled by gcc (FMI headers from fmpy) and
    zipped with src/modelDescription.xml as folder/<name>.fmu, or with fmi3 with
    src/modelDescription3.xml (and the same library) as folder/<name>3.fmu; name is the
    folder's name (and the modelIdentifier)."""
    from ..build.c_plant import compile_shared_library, zip_bytes
    src, folder = Path(src), Path(folder)
    name = src.name
    so = compile_shared_library(folder / f"{name}.so", src=src)
    md, platform = ("modelDescription3.xml", "x86_64-linux") if fmi3 else ("modelDescription.xml", "linux64")
    path = folder / f"{name}{'3' if fmi3 else ''}.fmu"
    path.write_bytes(zip_bytes({"modelDescription.xml": (src / md).read_bytes(),
                                f"binaries/{platform}/{name}.so": so.read_bytes()}))
    return path


def shared_library_imports(fmu, member, folder):
    """(undefined dynamic symbols, NEEDED libraries, nm's text) of the shared library
    `member` of an FMU, extracted into folder (nm -D --undefined-only, readelf -d; ELF of any
    machine).  The FMU has one library per platform folder (the compiled FMUs carry several
    platforms: fltrack/build/platforms.py), member among them."""
    with zipfile.ZipFile(fmu) as zf:
        libs = [n for n in zf.namelist() if n.endswith((".so", ".dll", ".dylib"))]
        assert member in libs, libs
        assert len({n.split("/")[1] for n in libs}) == len(libs), libs
        path = Path(folder) / "lib.so"
        path.write_bytes(zf.read(member))
    out = subprocess.run(["nm", "-D", "--undefined-only", str(path)], capture_output=True,
                         text=True, check=True).stdout
    undefined = [line.split()[-1] for line in out.splitlines() if line.split()[0] == "U"]
    dyn = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True).stdout
    needed = sorted(w.strip("[]") for line in dyn.splitlines() if "(NEEDED)" in line
                    for w in line.split() if w.startswith("["))
    return undefined, needed, out


def assert_needs_only_libc_and_libm(fmu, member, folder):
    """The FMU's shared library `member` imports symbols of glibc only and needs libc and
    libm only (nm, readelf: binutils must be there), nothing of Python."""
    import pytest
    if shutil.which("nm") is None:
        pytest.fail("nm (binutils) is needed to check the binary's undefined symbols")
    undefined, needed, out = shared_library_imports(fmu, member, folder)
    assert undefined and all("@GLIBC_" in s for s in undefined), out
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert "python" not in out.lower()


def core_only_fmu(src, dest, block="plant", keep=(), drop=(), me_only=False):
    """A copy of fltrack's FMU src at dest whose modelDescription.xml declares only the core
    of `block`'s contract (every variable of an optional extension deleted, except the names
    in keep; plus the names in drop deleted too, e.g. a core variable): a stand-in for a
    core-only FMU another tool exported.  FMI 2 and 3; the ModelStructure is rewritten (FMI
    2 indices renumbered, deleted dependencies removed).  The binary is unchanged: fltrack's
    FMUs (Python and compiled) map variables by value reference, so the variables left work
    as before and the deleted ones stay at their start values.  me_only: the CoSimulation
    element deleted too (an FMU with both interfaces becomes Model-Exchange-only).  Returns
    dest."""
    import re
    import xml.etree.ElementTree as ET
    from ..blocks import block as get_block
    iface = get_block(block).interface
    gone = {v.name for v in iface.variables if v.extension is not None} - set(keep) | set(drop)
    with zipfile.ZipFile(src) as zf:
        files = {i.filename: zf.read(i) for i in zf.infolist()}
    root = ET.fromstring(files["modelDescription.xml"])
    mv = root.find("ModelVariables")
    if me_only:
        if root.find("ModelExchange") is None:
            raise ValueError(f"{src} has no Model Exchange interface")
        root.remove(root.find("CoSimulation"))
    if root.get("fmiVersion") == "2.0":
        old = list(mv)
        index = {}
        for pos, el in enumerate(old, 1):
            if el.get("name") in gone:
                mv.remove(el)
            else:
                index[str(pos)] = str(len(index) + 1)
        for parent, unknown in [(p, u) for p in root.iter() for u in list(p)
                                if u.tag == "Unknown"]:
            if unknown.get("index") not in index:
                parent.remove(unknown)
                continue
            unknown.set("index", index[unknown.get("index")])
            deps = unknown.get("dependencies")
            if deps:
                kept = [index[d] for d in deps.split() if d in index]
                unknown.set("dependencies", " ".join(kept))
                kinds = unknown.get("dependenciesKind")
                if kinds:
                    kinds = [k for d, k in zip(deps.split(), kinds.split()) if d in index]
                    unknown.set("dependenciesKind", " ".join(kinds))
    else:
        vrs = set()
        for el in list(mv):
            if el.get("name") in gone:
                vrs.add(el.get("valueReference"))
                mv.remove(el)
        ms = root.find("ModelStructure")
        for el in list(ms):
            if el.get("valueReference") in vrs:
                ms.remove(el)
                continue
            deps = el.get("dependencies")
            if deps:
                kept = [d for d in deps.split() if d not in vrs]
                kinds = el.get("dependenciesKind")
                el.set("dependencies", " ".join(kept))
                if kinds:
                    el.set("dependenciesKind", " ".join(
                        k for d, k in zip(deps.split(), kinds.split()) if d not in vrs))
    text = ET.tostring(root, encoding="unicode")
    files["modelDescription.xml"] = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                                     + re.sub(r"ns\d+:", "", text)).encode()
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return dest


def exported_symbols(path):
    """The names of the defined dynamic symbols of a shared library (nm -D --defined-only):
    what a host loading it with global symbols can bind."""
    import pytest
    if shutil.which("nm") is None:
        pytest.fail("nm (binutils) is needed to list the binary's exported symbols")
    out = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True,
                         text=True, check=True).stdout
    return sorted(line.split()[-1] for line in out.splitlines() if line.strip())
