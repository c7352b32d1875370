"""A one-instruction fix to pythonfmu 0.7.0's Linux binary: no heap corruption at exit.

pythonfmu keeps the embedded interpreter's state in a static ``std::shared_ptr<PyState>``
and resets it from ``finalizePythonInterpreter``, an ``__attribute__((destructor))``
function (``PySlaveInstance.cpp``).  At process exit glibc runs the C++ static destructors
(``__cxa_atexit``) first and the ELF destructors (``_dl_fini``) after, so the shared_ptr is
already destroyed -- its control block freed -- when ``finalizePythonInterpreter`` assigns
nullptr to it: it decrements a reference count inside freed memory (and, should that count
read 1, calls a virtual function through it).  valgrind shows it in every process that
instantiated one of these FMUs ("Invalid read of size 4 ... in finalizePythonInterpreter,
8 bytes inside a block of size 128 free'd"), and with many FMU libraries loaded the
corrupted free list aborted a test process at exit ("corrupted double-linked list", rc 134,
about one run in six of the ecos test in system_tests/test_independent_masters.py).

The static destructor alone does everything the function was meant to do (it releases the
last reference, ~PyState finalizes the interpreter if the FMU started it).  The patch turns
``finalizePythonInterpreter`` into a bare return, after checking that the bytes it replaces
are the ones of the known binary; anything else is a build error.  On Windows the order is
the intended one (DllMain's DLL_PROCESS_DETACH runs before the DLL's static destructors), so
the win64 binary is shipped as it is.

pythonfmu3 0.3.4's FMI 3 binary (x86_64-linux) has the same function with the same defect;
``patch_pythonfmu3_binary`` applies the same one-byte fix to it (``fltrack.build.fmi3``).
"""
import struct

SYMBOL = b"finalizePythonInterpreter"
#: endbr64; push %rbp  ->  endbr64; ret
EXPECTED = bytes.fromhex("f30f1efa55")
PATCHED = bytes.fromhex("f30f1efac3")


class ElfPatchError(ValueError):
    pass


def _symbol_offset(data, name):
    """File offset of a defined function symbol of an ELF64 little-endian shared object."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ElfPatchError("not an ELF64 little-endian file")
    (e_shoff,) = struct.unpack_from("<Q", data, 0x28)
    e_shentsize, e_shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, e_shoff + i * e_shentsize)
                for i in range(e_shnum)]
    # (name, type, flags, addr, offset, size, link, info, addralign, entsize)
    for sh in sections:
        if sh[1] != 11:  # SHT_DYNSYM
            continue
        strtab = sections[sh[6]]
        for k in range(sh[5] // sh[9]):
            st_name, st_info, _, st_shndx, st_value, _ = struct.unpack_from(
                "<IBBHQQ", data, sh[4] + k * sh[9])
            start = strtab[4] + st_name
            if data[start:data.index(b"\0", start)] != name or st_shndx == 0:
                continue
            if st_info & 0xF != 2:  # STT_FUNC
                raise ElfPatchError(f"{name.decode()} is not a function")
            text = sections[st_shndx]
            if not text[3] <= st_value < text[3] + text[5]:
                raise ElfPatchError(f"{name.decode()} lies outside its section")
            return text[4] + (st_value - text[3])
    raise ElfPatchError(f"no defined symbol {name.decode()}")


def patch_function_entry(data, symbol, expected, patched, what):
    """data with the first bytes of function `symbol` replaced: `expected` -> `patched`
    (idempotent).  Raises ElfPatchError naming `what` if the bytes are neither."""
    offset = _symbol_offset(data, symbol)
    head = data[offset:offset + len(expected)]
    if head == patched:
        return data
    if head != expected:
        raise ElfPatchError(f"{symbol.decode()} starts with {head.hex()}, not {expected.hex()}: "
                            f"not {what}")
    return data[:offset] + patched + data[offset + len(patched):]


def patch_pythonfmu_binary(data):
    """The bytes of pythonfmu's linux64 binary with finalizePythonInterpreter made a no-op
    (idempotent).  Raises ElfPatchError if the binary is not the one this was written for."""
    return patch_function_entry(data, SYMBOL, EXPECTED, PATCHED, "pythonfmu 0.7.0's binary")


def is_patched(data):
    offset = _symbol_offset(data, SYMBOL)
    return data[offset:offset + len(PATCHED)] == PATCHED


# ---------------------------------------------------------------- pythonfmu3 0.3.4
#: pythonfmu3 0.3.4's x86_64-linux binary has the same function with the same defect: its
#: ``onLibraryUnload`` (``__attribute__((destructor))``, run by _dl_fini after the C++ static
#: destructors at process exit) jumps to ``finalizePythonInterpreter``, which assigns nullptr
#: to the already destroyed static ``shared_ptr<PyState>``.  Built without endbr64:
#: push %rbx; mov 0x29400(%rip),%rbx  ->  ret; (the rest never runs)
EXPECTED3 = bytes.fromhex("53488b1d00940200")
PATCHED3 = bytes.fromhex("c3488b1d00940200")


def patch_pythonfmu3_binary(data):
    """The bytes of pythonfmu3 0.3.4's x86_64-linux binary with finalizePythonInterpreter
    made a bare return (idempotent; ElfPatchError for any other binary)."""
    return patch_function_entry(data, SYMBOL, EXPECTED3, PATCHED3, "pythonfmu3 0.3.4's binary")


def is_patched3(data):
    offset = _symbol_offset(data, SYMBOL)
    return data[offset:offset + len(PATCHED3)] == PATCHED3
