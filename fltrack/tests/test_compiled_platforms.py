"""The compiled FMUs' platforms (fltrack/build/platforms.py, docs/compiled.md "Platforms"):
one .fmu with a binary per platform whose compiler is here, each of the right machine and
exporting the FMI functions, the x86_64-linux one the same bytes as a host-only build's;
what `fltrack build` says it builds and skips, and what `fltrack check` reports.  Where the
binaries run (wine, qemu): system_tests/test_c_host_platforms.py."""
import shutil
import struct
import subprocess
import zipfile

import pytest

from fltrack.build import platforms
from fltrack.build.c_plant import CBuildError
from fltrack.build.platforms import HOST, PLATFORMS, resolve

#: ELF e_machine / PE machine of each platform's binary
MACHINE = {"x86_64-linux": ("elf", 62), "aarch64-linux": ("elf", 183),
           "x86_64-windows": ("pe", 0x8664)}


def machine(data):
    if data[:4] == b"\x7fELF":
        return "elf", struct.unpack_from("<H", data, 18)[0]
    if data[:2] == b"MZ":
        pe = struct.unpack_from("<I", data, 0x3C)[0]
        assert data[pe:pe + 4] == b"PE\0\0"
        return "pe", struct.unpack_from("<H", data, pe + 4)[0]
    return None, None


def without(monkeypatch, *programs):
    real = shutil.which
    monkeypatch.setattr(platforms.shutil, "which",
                        lambda name, *a, **k: None if name in programs else real(name, *a, **k))


def test_the_portable_set_is_what_the_compilers_allow(monkeypatch):
    """Default: every platform whose compiler is on PATH, the others skipped with the reason
    (the compiler and its Debian package); asked for by name, a missing compiler or an
    unknown platform is an error; the host platform is always built, first."""
    without(monkeypatch, "aarch64-linux-gnu-gcc")
    chosen, skipped = resolve(cc="gcc")
    assert chosen[0].name == HOST and "aarch64-linux" not in [p.name for p in chosen]
    assert skipped == [("aarch64-linux", "C compiler 'aarch64-linux-gnu-gcc' not found on PATH "
                        "(Debian: apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross; "
                        "scripts/install-system-deps)")]
    with pytest.raises(CBuildError, match="^platform aarch64-linux: C compiler "
                                          "'aarch64-linux-gnu-gcc' not found on PATH"):
        resolve(["aarch64-linux"])
    with pytest.raises(CBuildError, match="unknown platform 'arm-linux': choose from "
                                          "x86_64-linux, x86_64-windows, aarch64-linux"):
        resolve(["arm-linux"])
    with pytest.raises(CBuildError, match="C compiler 'no-cc' not found on PATH"):
        resolve(cc="no-cc")
    assert [p.name for p in resolve([], cc="gcc")[0]] == [HOST]


def _exports(data, tmp_path, name):
    """The functions a binary exports (nm -D for ELF of any machine, the mingw objdump's
    export table for a DLL), or None without the tool."""
    lib = tmp_path / name
    lib.write_bytes(data)
    if name.endswith(".dll"):
        tool = shutil.which("x86_64-w64-mingw32-objdump")
        if tool is None:
            return None
        out = subprocess.run([tool, "-p", str(lib)], capture_output=True, text=True,
                             check=True).stdout
        table = out.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
        return {line.split()[-1] for line in table.splitlines() if line.strip()}
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True,
                         text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if " T " in line}


@pytest.mark.parametrize("standard", ["2.0", "3.0"])
def test_every_compiled_fmu_carries_every_platform(standard, compiled_fmus, compiled3, tmp_path):
    """Each compiled FMU holds binaries/<folder>/<id>.<so|dll> for each platform of the
    portable set here, each of its platform's machine; a DLL exports exactly the FMI
    functions the Linux binary exports (no CasADi function: CASADI_SYMBOL_EXPORT is empty)."""
    from fltrack.build.compiled import model_identifier, model_identifier3
    from fltrack.blocks import block as block_of
    fmus = compiled_fmus if standard == "2.0" else compiled3
    chosen, _ = resolve()
    for block, fmu in fmus.items():
        iface = block_of(block).core_class.interface
        mid = (model_identifier if standard == "2.0" else model_identifier3)(iface)
        with zipfile.ZipFile(fmu) as zf:
            names = {n for n in zf.namelist() if n.startswith("binaries/")}
            assert names == {p.binary(standard, mid) for p in chosen}, fmu
            fmi = None
            for p in chosen:
                data = zf.read(p.binary(standard, mid))
                assert machine(data) == MACHINE[p.name], (fmu, p.name)
                exported = _exports(data, tmp_path, p.binary(standard, mid).split("/")[-1])
                prefix = "fmi2" if standard == "2.0" else "fmi3"
                if p.name == HOST:
                    fmi = {n for n in exported if n.startswith(prefix)}
                    assert len(fmi) > 20
                elif p.ext == ".dll" and exported is not None:
                    assert exported == fmi, (fmu, exported ^ fmi)


def test_the_other_platforms_binaries_need_only_the_c_library(compiled_fmus, tmp_path):
    """The aarch64 library imports glibc symbols only and needs libc and libm (as the
    x86_64 one: test_the_binary_needs_only_libc_and_libm); the DLL imports from KERNEL32.dll
    and msvcrt.dll only (-static-libgcc: no libgcc DLL to ship)."""
    from fltrack.testing import shared_library_imports
    chosen = {p.name for p in resolve()[0]}
    for block, fmu in compiled_fmus.items():
        mid = f"fltrack_{block}_compiled"
        if "aarch64-linux" in chosen:
            undefined, needed, out = shared_library_imports(
                fmu, PLATFORMS["aarch64-linux"].binary("2.0", mid), tmp_path)
            assert undefined and all("@GLIBC_" in s for s in undefined), out
            assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
        tool = shutil.which("x86_64-w64-mingw32-objdump")
        if "x86_64-windows" in chosen and tool:
            dll = tmp_path / f"{mid}.dll"
            with zipfile.ZipFile(fmu) as zf:
                dll.write_bytes(zf.read(PLATFORMS["x86_64-windows"].binary("2.0", mid)))
            out = subprocess.run([tool, "-p", str(dll)], capture_output=True, text=True,
                                 check=True).stdout
            dlls = {line.split(":", 1)[1].strip() for line in out.splitlines()
                    if "DLL Name:" in line}
            assert dlls == {"KERNEL32.dll", "msvcrt.dll"}, (fmu, dlls)


def test_the_host_binary_is_a_host_only_builds(compiled_fmus, tmp_path):
    """The x86_64-linux binary of the portable FMU is the same bytes as the one of a build
    for x86_64-linux alone (same compiler, same flags: CFLAGS unchanged)."""
    from fltrack.build.compiled import build_compiled
    alone = build_compiled("plant", tmp_path, platforms=[HOST])
    with zipfile.ZipFile(alone) as a, zipfile.ZipFile(compiled_fmus["plant"]) as b:
        binary = PLATFORMS[HOST].binary("2.0", "fltrack_plant_compiled")
        assert [n for n in a.namelist() if n.startswith("binaries/")] == [binary]
        assert a.read(binary) == b.read(binary)
        assert a.read("sources/build.txt").count(b" was built with ") == 1


def test_fltrack_build_says_which_platforms_it_builds_and_skips(monkeypatch, tmp_path, capsys):
    from fltrack.build import compiled
    from fltrack.commands.files import _build_compiled
    from fltrack.master import MasterError
    without(monkeypatch, "aarch64-linux-gnu-gcc")
    monkeypatch.setattr(compiled, "COMPILED_BLOCKS", ("plant",))
    _build_compiled(tmp_path, None)
    out, err = capsys.readouterr()
    chosen = [p.name for p in resolve()[0]]
    assert out.startswith(f"compiled blocks for {', '.join(chosen)}\n")
    assert f"built {tmp_path / 'compiled' / 'plant.fmu'}\n" in out
    assert "skipped platform aarch64-linux: C compiler 'aarch64-linux-gnu-gcc' not found" in err
    with zipfile.ZipFile(tmp_path / "compiled" / "plant.fmu") as zf:
        assert {n.split("/")[1] for n in zf.namelist() if n.startswith("binaries/")} == \
            {PLATFORMS[n].fmi2_folder for n in chosen}
    with pytest.raises(MasterError, match="^--platforms aarch64-linux: platform aarch64-linux: "
                                          "C compiler 'aarch64-linux-gnu-gcc' not found"):
        _build_compiled(tmp_path, "aarch64-linux")
    # refused before anything is built
    from fltrack.cli import main
    assert main(["build", "--platforms", "arm-linux", "--out", str(tmp_path / "none")]) != 0
    assert capsys.readouterr().err == ("error: --platforms arm-linux: unknown platform "
                                       "'arm-linux': choose from x86_64-linux, x86_64-windows, "
                                       "aarch64-linux\n")
    assert not (tmp_path / "none").exists()


def test_fltrack_check_reports_the_platforms(compiled_fmus, compiled3, capsys):
    from fltrack.cli import main
    chosen = resolve()[0]
    for fmu, standard in ((compiled_fmus["plant"], "2.0"), (compiled3["plant"], "3.0")):
        assert main(["check", str(fmu)]) == 0
        out = capsys.readouterr().out
        folders = ", ".join(sorted(p.folder(standard) for p in chosen))
        assert out.startswith(f"{fmu}: 0 errors, 0 warnings\n")
        assert out.endswith(f"\n  platforms: {folders}; C sources\n"), out


def test_the_hosts_missing_tools_are_named(monkeypatch):
    """What the platform tests skip with (or, under FLTRACK_REQUIRE_ALL, fail on): the
    missing programs and the Debian packages that bring them."""
    from fltrack.toolchains import c_host
    real = shutil.which
    monkeypatch.setattr(c_host.shutil, "which",
                        lambda name, *a, **k: None if name in ("wine", "qemu-aarch64")
                        else real(name, *a, **k))
    assert c_host.target_missing("x86_64-windows") == (
        "wine not found on PATH (Debian: apt-get install gcc-mingw-w64-x86-64 wine; "
        "scripts/install-system-deps)")
    assert c_host.target_missing("aarch64-linux").startswith("qemu-aarch64 not found on PATH")
    with pytest.raises(c_host.CHostError, match="unknown host target 'arm'"):
        c_host.compile_host("/nonexistent", target="arm")
