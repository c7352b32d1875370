"""The fix to pythonfmu 0.7.0's exit-time use-after-free (fltrack/build/elf_patch.py)."""
import zipfile

import pytest

from fltrack.blocks import NAMES
from fltrack.build.fmi2 import pythonfmu_binaries
from fltrack.build.elf_patch import ElfPatchError, is_patched, patch_pythonfmu_binary
from fltrack.testing import VALGRIND_MISSING, exit_errors_under_valgrind

ORIGINAL = pythonfmu_binaries()["linux64"].read_bytes()


def _binary(fmu):
    with zipfile.ZipFile(fmu) as zf:
        name = next(n for n in zf.namelist() if n.startswith("binaries/linux64/"))
        return name, zf.read(name)


@pytest.mark.parametrize("block", NAMES)
def test_built_binaries_are_patched(fmus, block):
    _, data = _binary(fmus[block])
    assert is_patched(data) and not is_patched(ORIGINAL)
    assert len(data) == len(ORIGINAL)
    diff = [k for k, (a, b) in enumerate(zip(data, ORIGINAL)) if a != b]
    assert len(diff) == 1 and data[diff[0]] == 0xC3       # one byte: push %rbp -> ret


def test_patch_is_idempotent_and_refuses_unknown_binaries():
    once = patch_pythonfmu_binary(ORIGINAL)
    assert patch_pythonfmu_binary(once) == once
    with pytest.raises(ElfPatchError, match="not an ELF64"):
        patch_pythonfmu_binary(b"MZ" + ORIGINAL[2:])
    from fltrack.build.elf_patch import _symbol_offset
    s = _symbol_offset(ORIGINAL, b"finalizePythonInterpreter")
    changed = ORIGINAL[:s] + b"\x90" * 5 + ORIGINAL[s + 5:]
    with pytest.raises(ElfPatchError, match="not pythonfmu 0.7.0"):
        patch_pythonfmu_binary(changed)


EXIT_PROBE = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
for i in range(2):
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName=f"probe{i}",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate(); f.setupExperiment(startTime=0.0)
    f.enterInitializationMode(); f.exitInitializationMode(); f.doStep(0.0, 0.01)
    f.terminate(); f.freeInstance()
"""


@pytest.mark.skipif(VALGRIND_MISSING, reason="valgrind not installed (make system-deps)")
def test_no_use_after_free_at_exit(fmus, tmp_path):
    """valgrind on a process that instantiates the plant twice and exits: with pythonfmu's
    binary as shipped, finalizePythonInterpreter touches freed memory; with ours, not."""
    name, _ = _binary(fmus["plant"])
    shipped, ours = exit_errors_under_valgrind(fmus["plant"], name, ORIGINAL, EXIT_PROBE, tmp_path)
    assert shipped > 0      # the bug is real (and this test can see it)
    assert ours == 0
