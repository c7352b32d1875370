"""Build fmus/compiled/<block>.fmu: a block as a compiled FMI 2.0 FMU (Model Exchange and
Co-Simulation) that needs no Python at run time, generated from the block's Python core; and
fmus/compiled/fmi3/<block>.fmu, the same generated C as an FMI 3.0 FMU (ME and CS).

Generation (docs/compiled.md):

1. **Trace the core.**  The core's functions are run once on CasADi SX symbols instead of
   floats: ``_setup(p)`` + ``initial_state()`` (the initial state from the parameters),
   ``substep(t, h, x, u)`` (one integration substep; the C layer repeats it
   ceil(h/max_substep) times, the count being a value branch), ``derivatives(t, x, u)``
   and ``outputs(t, x, u)``.  The parameters are symbols (inputs of every generated
   function), not numbers.  While tracing, ``fltrack.geometry.OPS`` is swapped for
   :class:`SxOps` (``if_else``, ``fmax``, ...), so the explicit guards of the core
   (``geometry.branch/select/fails``) become SX conditionals.
2. **Record the parameter checks.**  The core's ``__init__`` checks its parameters through
   ``contract.Params`` methods (``require_finite``, ``positive``, ``inertia``,
   ``rotation``).  :class:`RecordingParams` runs that ``__init__`` with symbols and records
   each check with its message parts and the traced quantities it tests; the C layer
   evaluates them in the same order and writes the same messages.
   A check under one value of a Boolean parameter (``Params.choose``) carries that
   condition.  The run-time checks of the traced equations (``geometry.guard``: the
   controller's thrust floor and zero crossing) are recorded per traced function as a
   second output ``g`` and a guard table; the C layer makes them after each call.
3. **Generate C.**  casadi.CodeGenerator writes the six functions (blk_init, blk_checks,
   blk_substep, blk_derivatives, blk_outputs, blk_jvp = d(dx, y)/d(x, u) v for
   fmi2GetDirectionalDerivative; a core's TRACED_CALLS as functions they call) to blk_gen.c; block.h holds the interface
   table (names, causalities, start values, value references = table order) and the
   check table; fltrack/build/c/fmi2_block.c is the one FMI 2.0 layer for every block,
   fmi3_block.c the FMI 3.0 one, both on block_core.c (what does not depend on the version).
4. **Compile and zip** (gcc -std=c99 -O2 -fPIC -shared -fvisibility=hidden, -lm; fixed zip
   dates and order), for each platform whose compiler is here, at once
   (fltrack/build/platforms.py).  The FMU is a source FMU: sources/ listed in the FMI 2
   SourceFiles or the FMI 3 sources/buildDescription.xml, guid.h with the GUID the binary
   accepts.

CasADi is imported only by this generator (host side); the generated C needs only libc and
libm.  Steps 1-2 are compiled_trace.py, step 3 compiled_c.py (re-exported here), step 4
and the model descriptions this module.
"""
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path
from xml.etree import ElementTree as ET

from .. import __version__, blocks
from ..fmi3_runtime import expand_states
from .c_plant import CBuildError, compiler_version, fmi2_header_dir, zip_bytes
from .fmi2 import model_description
from .fmi3 import derivative_unit
from .platforms import HOST, PLATFORMS
from .platforms import cflags as platform_cflags
from .platforms import compiler as platform_compiler
from .platforms import resolve as resolve_platforms

# the tracing and the C sources, re-exported (tests and benchmarks import them here)
from .compiled_c import (BLOCK_H_FORMAT, C_CORE, C_DIR, C_LAYER, EXACT_RANGE_TEXT,  # noqa: F401
                         GUARD_KINDS, block_header, clear_sources_cache, generated_sources,
                         instruction_counts, nonfinite_text)
from .compiled_trace import (SUBSTEP_PARAMETER, RecordingParams, SxOps, require_casadi,  # noqa: F401
                             trace, tracing)

DEFAULT_OUT = blocks.FMU_DIR / "compiled"
#: -fvisibility=hidden: the binary exports the FMI functions only (the sources also say so:
#: compiled_c.HIDDEN_PREAMBLE, block_core.h), docs/compiled.md "Source FMUs"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-unused-parameter", "-Werror")
#: the C files a tool compiles to rebuild the binary (FMI 2 SourceFiles, FMI 3
#: buildDescription.xml), the layer first; every header they include is in sources/ too
SOURCE_FILES = ("block_core.c", "blk_gen.c")
#: the blocks this build generates (the registry's compiled flag, fltrack/blocks.py)
COMPILED_BLOCKS = tuple(b.name for b in blocks.BLOCKS if b.compiled)


def model_identifier(interface):
    """modelIdentifier and binary name: not the Python FMU's (a library's name is its id)."""
    return f"{interface.model_name}_compiled"


# ------------------------------------------------------------------ model description
def compiled_model_description(block, guid):
    """modelDescription.xml: the FMI 2 CS description of the interface table (same value
    references) with the ModelExchange element, the states (value references after the
    table) and their derivatives."""
    iface = blocks.block(block).core_class.interface
    root = ET.fromstring(model_description(iface, guid))
    mid = model_identifier(iface)
    root.set("generationTool", f"fltrack {__version__} (fltrack.build.compiled, CasADi-generated C)")
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", mid)
    cs.set("needsExecutionTool", "false")
    cs.set("providesDirectionalDerivative", "true")
    me = ET.Element("ModelExchange", {
        "modelIdentifier": mid, "needsExecutionTool": "false",
        "completedIntegratorStepNotNeeded": "true", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "true"})
    root.insert(list(root).index(cs), me)
    for kind in (me, cs):  # a source FMU (FMI 2.0 SourceFiles): any tool can rebuild it
        files = ET.SubElement(kind, "SourceFiles")
        for name in (C_LAYER.name, *SOURCE_FILES):
            ET.SubElement(files, "File", {"name": name})
    states = expand_states(iface.states)
    n_table, n = len(iface.variables), len(states)
    units = root.find("UnitDefinitions")
    have = {u.get("name") for u in units}
    mv = root.find("ModelVariables")
    for k, (name, unit, desc) in enumerate(states):
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": name, "valueReference": str(n_table + k),
            "description": f"continuous state {k + 1} of {n} (Model Exchange): {desc}",
            "causality": "local", "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": unit})
    for k, (name, unit, desc) in enumerate(states):
        dunit, exps = derivative_unit(unit)
        if dunit not in have:
            have.add(dunit)
            el = ET.SubElement(units, "Unit", {"name": dunit})
            if exps:
                ET.SubElement(el, "BaseUnit", {a: str(e) for a, e in exps.items()})
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": f"der({name})", "valueReference": str(n_table + n + k),
            "description": f"derivative of {name}", "causality": "local",
            "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": dunit, "derivative": str(n_table + k + 1)})
    units[:] = sorted(units, key=lambda u: u.get("name"))
    ms = root.find("ModelStructure")
    outs, iu = ms.find("Outputs"), ms.find("InitialUnknowns")
    index = {v.name: i + 1 for i, v in enumerate(iface.variables)}
    params = sorted(index[p] for p in iface.parameters)
    inputs = sorted(index[p] for p in iface.inputs)
    state_idx = [n_table + k + 1 for k in range(n)]
    # ME: an output depends on the states (and its feedthrough inputs)
    for el in outs:
        deps = sorted(set(state_idx) | {int(d) for d in el.get("dependencies").split()})
        el.set("dependencies", " ".join(map(str, deps)))
    der = ET.Element("Derivatives")
    for k in range(n):
        ET.SubElement(der, "Unknown", {"index": str(n_table + n + k + 1),
                                       "dependencies": " ".join(map(str, state_idx + inputs))})
    ms.insert(1, der)
    for k in range(n):  # the states (from the parameters) and their derivatives
        ET.SubElement(iu, "Unknown", {"index": str(n_table + k + 1),
                                      "dependencies": " ".join(map(str, params))})
    for k in range(n):
        ET.SubElement(iu, "Unknown", {"index": str(n_table + n + k + 1),
                                      "dependencies": " ".join(map(str, params + inputs))})
    iu[:] = sorted(iu, key=lambda e: int(e.get("index")))
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"

DOCUMENTATION = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name} (compiled)</title></head>
<body><h1>{name} (compiled)</h1>
<p>{description}</p>
<p>FMI 2.0 Model Exchange and Co-Simulation in C, generated by fltrack.build.compiled from
the block's Python core (traced with CasADi SX); no Python at run time.  A communication
step h makes ceil(h/max_substep) substeps of the core's integrator.  See docs/compiled.md
in the fltrack repository.</p></body></html>
"""

# ------------------------------------------------------------------ build
def compile_library(sources, out_path, cc="gcc", layer="fmi2_block.c", platform=None,
                    label="the block"):
    """gcc the FMI layer (fmi2_block.c or fmi3_block.c: fmpy's c-code/ has both standards'
    headers), block_core.c and blk_gen.c into the shared library out_path, for `platform`
    (a platforms.Platform: its flags, fltrack/build/platforms.py; None: the host's, cc);
    label names the block in the line said when its generated C is compiled."""
    platform = platform or PLATFORMS[HOST]
    flags = platform_cflags(platform, CFLAGS)
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the compiled FMUs need gcc")
    headers = fmi2_header_dir()
    with tempfile.TemporaryDirectory(prefix="fltrack_cc_") as tmp:
        for n, data in sources.items():
            (Path(tmp) / n).write_bytes(data)
        obj = Path(tmp) / "blk_gen.o"
        obj.write_bytes(_generated_object(cc, flags, sources["blk_gen.c"], sources["blk_gen.h"],
                                          f"{label} for {platform.name}"))
        _run_cc([cc, *flags, f"-I{headers}", f"-I{tmp}", str(Path(tmp) / layer),
                 str(Path(tmp) / "block_core.c"), str(obj), "-o", str(out_path), "-lm",
                 *platform.link])
    return Path(out_path)


def _run_cc(cmd):
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CBuildError(f"compiling the generated sources failed:\n{' '.join(cmd)}\n{proc.stderr}")


def clear_caches():
    """Forget the traced sources and compiled objects of this process (a test of the build's
    reproducibility traces and compiles again)."""
    clear_sources_cache()
    _generated_object.cache_clear()


#: a generated C file at least this large [bytes] is said to take minutes: the exosystem's
#: (2.1 MB) takes gcc -O2 3.5 min on a 2-core machine alone, 7-8 min while other builds run;
#: the planar blocks' 31-66 kB take 2-4 s (docs/compiled.md, measured)
SLOW_C_BYTES = 1_000_000


@functools.lru_cache(maxsize=16)
def _generated_object(cc, flags, gen_c, gen_h, label="the block"):
    """blk_gen.o (bytes) of the generated functions, compiled once per process and compiler
    (cc and its flags) for the FMI 2 and the FMI 3 layer (the exosystem's blk_gen.c takes
    gcc minutes at -O2: a line on stderr says so when it starts)."""
    from ..studies.console import phase
    slow = (" -- this takes minutes (the exosystem's: 3.5 min on a 2-core machine, "
            "docs/compiled.md)" if len(gen_c) >= SLOW_C_BYTES else "")
    phase(f"compiling the generated C of {label} ({len(gen_c) / 1e6:.2g} MB, {cc} -O2){slow} ...")
    with tempfile.TemporaryDirectory(prefix="fltrack_cc_") as tmp:
        (Path(tmp) / "blk_gen.c").write_bytes(gen_c)
        (Path(tmp) / "blk_gen.h").write_bytes(gen_h)
        obj = Path(tmp) / "blk_gen.o"
        _run_cc([cc, *(f for f in flags if f != "-shared"), "-c", f"-I{tmp}",
                 str(Path(tmp) / "blk_gen.c"), "-o", str(obj)])
        return obj.read_bytes()

def build_notes(cc, mid, layer="fmi2_block.c", standard="2.0", platforms=None):
    """sources/build.txt: for each platform, the binary, its compiler's version and the
    command (no machine-specific paths); how to rebuild from the sources elsewhere."""
    parts = []
    for p in platforms or (PLATFORMS[HOST],):
        pcc, lib = platform_compiler(p, cc), Path(p.binary(standard, mid)).name
        parts.append(f"{p.binary(standard, mid)} ({p.name}) was built with "
                     f"{compiler_version(pcc)}:\n\n    {pcc} {' '.join(platform_cflags(p, CFLAGS))} "
                     f"-I<FMI {standard} headers> {layer} block_core.c blk_gen.c -o {lib} -lm"
                     + "".join(f" {f}" for f in p.link) + "\n\n")
    where = ("modelDescription.xml's SourceFiles" if standard == "2.0"
             else "buildDescription.xml")
    return ("".join(parts) + "blk_gen.c/.h: CasADi-generated from the block's Python core; "
            "block.h: the interface and check tables (fltrack.build.compiled); blk_names.h: "
            "the generated functions' prefixed names; guid.h: the GUID the binary accepts.\n"
            f"To rebuild on another platform: compile the files of {where} as C99 with the FMI "
            f"{standard} headers on the include path and link the C math library (-lm), e.g. "
            "fmpy.build.build_platform_binary (on Windows with -DCASADI_SYMBOL_EXPORT= so that "
            "the generated functions are not exported).  Only the FMI functions are exported "
            "(the sources hide the rest).\n").encode()


GUID_HEADER = """/* guid.h -- generated by fltrack.build.compiled: the GUID (FMI 2) or instantiationToken
 * (FMI 3) of this FMU's modelDescription.xml; the layer's fmi2Instantiate /
 * fmi3Instantiate* refuse any other.  The GUID hashes every member of the FMU but the
 * binaries, the build notes and the two that carry it (modelDescription.xml and this file). */
#define FMU_GUID "%s"
"""


def build_description3(mid, layer):
    """sources/buildDescription.xml of the compiled FMI 3 FMU (the FMI 3.0 build description
    schema, as the Reference-FMUs write theirs): one C99 SourceFileSet, no include
    directory (every header is in sources/) and no preprocessor definition needed."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {
        "modelIdentifier": mid,
        "description": "the C math library (libm) must be linked where it is a library of its own"})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in (layer, *SOURCE_FILES):
        ET.SubElement(fs, "SourceFile", {"name": name})
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def fmu_files(block, cc="gcc", reuse=None, platforms=None):
    """The FMU's members; reuse: an FMU built before, whose binaries are kept if they were
    built from the same sources with the same compilers (_previous_binaries); platforms:
    platform tuples (fltrack/build/platforms.py), None: every one whose compiler is here."""
    iface = blocks.block(block).core_class.interface
    return _fmu_files(block, cc, reuse, model_identifier(iface), generated_sources(block),
                      C_LAYER.name, "2.0", DOCUMENTATION, compiled_model_description, platforms)


def _fmu_files(block, cc, reuse, mid, src, layer, standard, documentation, description,
               platforms=None):
    """{archive path: bytes} of a compiled FMU of either standard: the generated sources src
    with the FMI layer `layer`, the build notes, the documentation, the model description
    (description(block, guid or token), the GUID hashing every other member but the
    binaries, the build notes -- so a binary is the same bytes whichever platforms are built
    beside it -- and sources/guid.h, which carries it for the binary's check), and
    binaries/<folder>/<mid>.<so|dll> for each platform (compiled, the platforms' compilers at
    once, or the ones of reuse: fmu_files)."""
    chosen = resolve_platforms(platforms, cc)[0]
    iface = blocks.block(block).core_class.interface
    files = {f"sources/{n}": data for n, data in src.items()}
    files["documentation/index.html"] = documentation.format(
        name=iface.model_name, description=iface.description).encode()
    digest = hashlib.sha256()
    for n in sorted(files):
        digest.update(n.encode() + b"\0" + files[n] + b"\0")
    guid = "{" + str(uuid.UUID(hex=digest.hexdigest()[:32])) + "}"
    files["sources/build.txt"] = build_notes(cc, mid, layer, standard, chosen)
    files["modelDescription.xml"] = description(block, guid)
    src = dict(src, **{"guid.h": (GUID_HEADER % guid).encode()})  # the binary checks it
    files["sources/guid.h"] = src["guid.h"]
    binaries = {p.binary(standard, mid): p for p in chosen}
    old = _previous_binaries(reuse, files, binaries)
    if old is not None:
        files.update(old)
        return files
    files.update(compile_platforms(src, mid, cc, layer, binaries, label=block))
    return files


def compile_platforms(src, mid, cc, layer, binaries, label="the block"):
    """{archive path: library bytes} for {archive path: Platform}: the platforms' compilers
    run at once (threads waiting on gcc processes; the object of the generated code is
    cached per compiler, so the FMI 3 FMU after the FMI 2 one only links)."""
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        path, p = item
        with tempfile.TemporaryDirectory(prefix="fltrack_so_") as tmp:
            lib = Path(tmp) / Path(path).name
            return path, compile_library(src, lib, platform_compiler(p, cc), layer=layer,
                                         platform=p, label=label).read_bytes()
    jobs = len(binaries) if (os.cpu_count() or 1) > 1 else 1
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return dict(pool.map(one, sorted(binaries.items())))


def _previous_binaries(fmu, files, binaries):
    """{path: bytes} of the binaries of an FMU built before from the same sources (every
    other member the same bytes: the sources, the build notes with each platform's compiler
    version and flags, the model description whose GUID hashes them; the same platforms),
    else None: gcc is deterministic, so compiling again would give the same bytes
    (test_the_build_is_reproducible)."""
    import zipfile
    if fmu is None or not Path(fmu).is_file():
        return None
    try:
        with zipfile.ZipFile(fmu) as zf:
            if sorted(zf.namelist()) != sorted([*files, *binaries]):
                return None
            if any(zf.read(n) != data for n, data in files.items()):
                return None
            return {b: zf.read(b) for b in binaries}
    except (OSError, zipfile.BadZipFile):
        return None

def build_compiled(block, out_dir=DEFAULT_OUT, cc="gcc", files=None, platforms=None):
    """Write out_dir/<block>.fmu; returns its path (CBuildError without casadi or gcc).
    files: the function giving the FMU's files (fmu_files, the FMI 2 FMU; fmu3_files);
    platforms: platform tuples, None: the portable set (every platform whose compiler is
    on PATH: fltrack/build/platforms.py)."""
    require_casadi()
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the compiled FMUs need gcc")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{block}.fmu"
    data = zip_bytes((files or fmu_files)(block, cc, reuse=path, platforms=platforms))
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return path

def build_all_compiled(out_dir=DEFAULT_OUT, cc="gcc", platforms=None):
    return [build_compiled(b, out_dir, cc, platforms=platforms) for b in COMPILED_BLOCKS]

# ------------------------------------------------------------------ FMI 3.0
#: fmus/compiled/fmi3/<block>.fmu: the same generated functions under the FMI 3.0 layer
DEFAULT_OUT3 = DEFAULT_OUT / "fmi3"
C_LAYER3 = C_DIR / "fmi3_block.c"


def model_identifier3(interface):
    """modelIdentifier of the compiled FMI 3 FMU (neither the Python FMI 3 FMU's nor the
    compiled FMI 2 FMU's)."""
    return f"{interface.model_name}_compiled_fmi3"


def compiled_model_description3(block, token):
    """modelDescription.xml of the compiled FMI 3.0 FMU: the Python FMI 3 FMU's description
    (fltrack.build.fmi3.model_description3, from the same interface table: same variables,
    value references, units, states, ModelStructure) with this FMU's modelIdentifier, no
    execution tool, and the derivatives of the traced Jacobian (directional and adjoint)."""
    from .fmi3 import instance_class, model_description3
    iface = blocks.block(block).core_class.interface
    root = ET.fromstring(model_description3(iface, instance_class(block), token))
    root.set("generationTool", f"fltrack {__version__} (fltrack.build.compiled, CasADi-generated C)")
    for kind in ("ModelExchange", "CoSimulation"):
        el = root.find(kind)
        el.set("modelIdentifier", model_identifier3(iface))
        el.set("needsExecutionTool", "false")
        el.set("providesDirectionalDerivatives", "true")
        el.set("providesAdjointDerivatives", "true")
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


DOCUMENTATION3 = DOCUMENTATION.replace("FMI 2.0 Model Exchange", "FMI 3.0 Model Exchange")


def fmu3_files(block, cc="gcc", reuse=None, platforms=None):
    """{archive path: bytes} of the compiled FMI 3 FMU: the FMI 2 FMU's generated sources
    with fmi3_block.c for fmi2_block.c; reuse and platforms as for fmu_files."""
    iface = blocks.block(block).core_class.interface
    src = generated_sources(block)
    del src[C_LAYER.name]
    src[C_LAYER3.name] = C_LAYER3.read_bytes()
    src["buildDescription.xml"] = build_description3(model_identifier3(iface), C_LAYER3.name)
    return _fmu_files(block, cc, reuse, model_identifier3(iface), src, C_LAYER3.name, "3.0",
                      DOCUMENTATION3, compiled_model_description3, platforms)


def build_compiled3(block, out_dir=DEFAULT_OUT3, cc="gcc", platforms=None):
    """Write out_dir/<block>.fmu, the compiled FMI 3.0 ME + CS FMU; returns its path
    (CBuildError without casadi or gcc); platforms as for build_compiled."""
    return build_compiled(block, out_dir, cc, files=fmu3_files, platforms=platforms)


def build_all_compiled3(out_dir=DEFAULT_OUT3, cc="gcc", platforms=None):
    return [build_compiled3(b, out_dir, cc, platforms=platforms) for b in COMPILED_BLOCKS]


if __name__ == "__main__":  # python -m fltrack.build.compiled [OUT_DIR]
    import sys
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    for p in build_all_compiled(out) + build_all_compiled3(out / "fmi3"):
        print(p)
