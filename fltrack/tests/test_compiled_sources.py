"""The compiled FMUs as source FMUs whose binaries behave in any host (issue 22, items 2 and 6;
docs/compiled.md "Source FMUs, exported symbols, GUID"), FMI 2 and FMI 3, every compiled
block of the registry:

* the sources: FMI 2 `<SourceFiles>` in ModelExchange and CoSimulation, FMI 3
  `sources/buildDescription.xml` (valid against fmpy's copy of the FMI 3 schema), every file
  they list and every header those include present in sources/ (the FMI headers excepted);
* the binary exports the FMI functions only (`nm -D --defined-only`);
* two different compiled blocks in one process, the first loaded with RTLD_GLOBAL (a host
  that loads FMUs with global symbols): the second runs its reference experiment as it does
  alone, bit for bit.  Before the prefixed, hidden generated functions (main of 2026-12-24)
  both blocks exported blk_substep, blk_init, ... and the plant's first fmi2DoStep /
  fmi3DoStep returned Error with the controller preloaded;
* fmi2Instantiate / fmi3Instantiate* refuse another GUID / instantiationToken (NULL and a
  message naming both) and take the resource location as the standards say.

The rebuild of the binaries out of the sources by fmpy (and case (iii) on them):
system_tests/test_source_fmus.py."""
import ctypes
import functools
import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from fltrack.build.compiled import COMPILED_BLOCKS, SOURCE_FILES
from fltrack.master.fmi_log import FmiLogger
from fltrack.testing.binaries import exported_symbols as exported

LAYER = {"fmi2": "fmi2_block.c", "fmi3": "fmi3_block.c"}
FMI_HEADERS = {"fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h",
               "fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"}


@pytest.fixture(scope="module")
def built(compiled_fmus, compiled3):
    return {"fmi2": compiled_fmus, "fmi3": compiled3}


def _binary(fmu, folder):
    """The FMU's shared library for this machine (x86_64-linux: binaries/linux64/ in FMI 2,
    binaries/x86_64-linux/ in FMI 3; the other platforms' exports are
    fltrack/tests/test_compiled_platforms.py's), extracted into folder."""
    with zipfile.ZipFile(fmu) as zf:
        libs = [n for n in zf.namelist() if n.startswith(("binaries/linux64/",
                                                          "binaries/x86_64-linux/"))
                and n.endswith(".so")]
        assert len(libs) == 1, libs
        path = Path(folder) / Path(libs[0]).name
        path.write_bytes(zf.read(libs[0]))
    return path


@pytest.mark.parametrize("block", COMPILED_BLOCKS)
@pytest.mark.parametrize("std", ["fmi2", "fmi3"])
def test_the_fmu_carries_the_sources_it_lists(built, std, block):
    from fmpy.validation import validate_fmu
    fmu = built[std][block]
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        sources = {n[len("sources/"):]: zf.read(n) for n in names if n.startswith("sources/")}
        md_xml = zf.read("modelDescription.xml").decode()
    md = read_model_description(str(fmu))   # FMI 3: reads and validates buildDescription.xml
    want = [LAYER[std], *SOURCE_FILES]
    assert [(c.modelIdentifier, [s.sourceFiles for s in c.sourceFileSets])
            for c in md.buildConfigurations] == [(md.coSimulation.modelIdentifier, [want])]
    if std == "fmi2":   # in both interfaces (FMI 2.0: SourceFiles of ModelExchange and CoSimulation)
        for kind in ("ModelExchange", "CoSimulation"):
            el = re.search(rf"<{kind}\b.*?</{kind}>", md_xml, re.S).group(0)
            assert re.findall(r'<File name="([^"]+)"', el) == want, el
    else:
        assert md.buildConfigurations[0].sourceFileSets[0].language == "C99"
        assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier
    assert validate_fmu(str(fmu)) == []
    # standalone: every file compiled and every header they include is in sources/
    assert set(want) <= set(sources)
    todo, seen = list(want), set()
    while todo:
        name = todo.pop()
        seen.add(name)
        for inc in re.findall(rb'#include "([^"]+)"', sources[name]):
            inc = inc.decode()
            if inc not in FMI_HEADERS and inc not in seen:
                assert inc in sources, f"{name} includes {inc}, not in sources/"
                todo.append(inc)
    assert {"guid.h", "blk_names.h", "block.h", "blk_gen.h", "block_core.h"} <= seen
    guid = re.search(r'#define FMU_GUID "([^"]+)"', sources["guid.h"].decode()).group(1)
    assert guid == md.guid


@pytest.mark.parametrize("block", COMPILED_BLOCKS)
@pytest.mark.parametrize("std", ["fmi2", "fmi3"])
def test_the_binary_exports_the_fmi_functions_only(built, std, block, tmp_path):
    names = exported(_binary(built[std][block], tmp_path))
    assert {f"{std}DoStep", f"{std}FreeInstance", f"{std}GetVersion"} <= set(names), names
    assert [n for n in names if not n.startswith(std)] == [], names


# ------------------------------------------------------------------ global symbols
GLOBAL_RUN = r"""
import ctypes, os, sys, numpy as np
pre, block, fmu, out = sys.argv[1:5]
if pre != "-":
    ctypes.CDLL(pre, mode=os.RTLD_GLOBAL)      # a host loading FMUs with global symbols
from fltrack.build.ref_results import simulate
_, result = simulate(block, fmu)
np.save(out, result)
"""


def _reference_run(block, fmu, out, preload="-"):
    run = subprocess.run([sys.executable, "-c", GLOBAL_RUN, str(preload), block, str(fmu), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (f"{block} with {preload} loaded globally first:\n"
                                 f"{run.stderr[-2000:]}")
    return np.load(out)


@pytest.mark.parametrize("first, second", [("controller", "plant"), ("plant", "controller")])
@pytest.mark.parametrize("std", ["fmi2", "fmi3"])
def test_two_blocks_loaded_with_global_symbols_run_as_alone(built, std, first, second, tmp_path):
    """The binary of `first` loaded with RTLD_GLOBAL into the process before fmpy loads
    `second`'s (RTLD_LOCAL): `second`'s reference experiment (fltrack/build/ref_results.py)
    gives the same result as in a process of its own, every output at every step bit for
    bit (bound 0: the same binary on the same inputs; only symbol binding could differ), and
    the outputs move (the experiment is not trivially constant)."""
    if first not in built[std] or second not in built[std]:
        pytest.skip(f"{first} and {second} are not both compiled blocks")
    fmu = built[std][second]
    alone = _reference_run(second, fmu, tmp_path / "alone.npy")
    both = _reference_run(second, fmu, tmp_path / "both.npy", _binary(built[std][first], tmp_path))
    assert alone.dtype.names == both.dtype.names and len(alone) > 100
    moving = [n for n in alone.dtype.names[1:] if np.ptp(alone[n]) > 0]
    assert moving, "no output of the reference experiment changes"
    for n in alone.dtype.names:
        assert np.array_equal(alone[n], both[n]), n


# ------------------------------------------------------------------ GUID, resources
@functools.lru_cache(maxsize=None)
def _unzipped(fmu):
    return extract(str(fmu))


def _fmi2_instantiate(fmu, guid, resources, name="inst"):
    """(component or None, [(status label, message)]) of fmi2Instantiate (Co-Simulation)."""
    from fmpy.fmi2 import FMU2Slave, fmi2CoSimulation
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=_unzipped(fmu),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    logger = FmiLogger()
    logger.ensure()
    c = slave._functions["fmi2Instantiate"](
        name.encode(), fmi2CoSimulation, None if guid is None else guid.encode(),
        None if resources is None else resources.encode(), ctypes.byref(logger.callbacks), 0, 0)
    msgs = logger.messages(name, "ok")
    if c:
        slave._functions["fmi2FreeInstance"](c)
    return (c or None), msgs, md.guid


@pytest.mark.parametrize("block", COMPILED_BLOCKS)
def test_fmi2_instantiate_checks_the_guid_and_takes_resource_uris(built, block, tmp_path):
    """A wrong GUID (or none): NULL and an error naming both GUIDs; the right one with the
    resource location as FMI 2.0 has it (a file URI of the resources folder in its forms,
    percent-encoded, or NULL: the FMU has none): an instance, no message; any other string:
    an instance and a warning naming it (the FMU has no resources to read)."""
    fmu = built["fmi2"][block]
    c, msgs, guid = _fmi2_instantiate(fmu, "{00000000-0000-0000-0000-000000000000}", None)
    assert c is None and len(msgs) == 1 and msgs[0][0] == "error", msgs
    assert "GUID {00000000-0000-0000-0000-000000000000} is not this binary's " + guid in msgs[0][1]
    c, msgs, _ = _fmi2_instantiate(fmu, None, None)
    assert c is None and "GUID (null) is not this binary's" in msgs[0][1], msgs
    res = Path(_unzipped(fmu)) / "resources"
    for uri in (res.as_uri(), res.as_uri().replace("file:///", "file:/"),
                res.as_uri().replace("file:///", "file://localhost/"), "file:///a%20b/resources/",
                None, ""):
        c, msgs, _ = _fmi2_instantiate(fmu, guid, uri)
        assert c is not None and msgs == [], (uri, msgs)
    for bad in (str(res), "http://example.org/resources", "file:///a%2/resources"):
        c, msgs, _ = _fmi2_instantiate(fmu, guid, bad)
        assert c is not None and [m[0] for m in msgs] == ["warning"], (bad, msgs)
        assert f"fmuResourceLocation '{bad}' is not a file URI" in msgs[0][1]


def _fmi3_instantiate(fmu, token, resources, me, name="inst"):
    from fmpy.fmi3 import (FMU3Slave, fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback,
                           fmi3LogMessageCallback)
    md = read_model_description(str(fmu))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=_unzipped(fmu),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    f = slave._functions
    msgs = []
    cb = fmi3LogMessageCallback(lambda env, status, cat, msg: msgs.append((status, msg.decode())))
    tok = None if token is None else token.encode()
    res = None if resources is None else resources.encode()
    if me:
        c = f["fmi3InstantiateModelExchange"](name.encode(), tok, res, False, True,
                                              fmi3InstanceEnvironment(), cb)
    else:
        c = f["fmi3InstantiateCoSimulation"](name.encode(), tok, res, False, True, False, False,
                                             None, 0, fmi3InstanceEnvironment(), cb,
                                             fmi3IntermediateUpdateCallback())
    if c:
        f["fmi3FreeInstance"](c)
    return (c or None), msgs, md.guid


@pytest.mark.parametrize("block", COMPILED_BLOCKS)
@pytest.mark.parametrize("me", [False, True])
def test_fmi3_instantiate_checks_the_token_and_takes_a_resource_path(built, block, me):
    """A wrong instantiationToken (or none): NULL and an error naming both; the right one
    with a native resource path or NULL (FMI 3.0: NULL for an FMU without resources): an
    instance, no message."""
    fmu = built["fmi3"][block]
    fname = "fmi3InstantiateModelExchange" if me else "fmi3InstantiateCoSimulation"
    for token in ("{00000000-0000-0000-0000-000000000000}", None):
        c, msgs, guid = _fmi3_instantiate(fmu, token, None, me)
        assert c is None and len(msgs) == 1 and msgs[0][0] == 3, msgs
        assert (f"{fname}: instantiationToken {token or '(null)'} is not this binary's {guid}"
                in msgs[0][1]), msgs
    res = str(Path(_unzipped(fmu)) / "resources") + os.sep
    for path in (res, None):
        c, msgs, _ = _fmi3_instantiate(fmu, guid, path, me)
        assert c is not None and msgs == [], (path, msgs)


def test_fmi2_and_fmi3_guids_differ_and_hash_the_sources(built):
    """Each FMU's GUID is its own (FMI 2 and FMI 3 of a block, and the blocks, differ):
    a binary accepts only the description it was built with."""
    guids = [read_model_description(str(built[s][b])).guid for s in built for b in built[s]]
    assert len(set(guids)) == len(guids), json.dumps(guids)
