"""The platforms a compiled FMU carries binaries for (fltrack.build.compiled, docs/compiled.md
"Platforms"): the build machine's x86_64-linux and, where their cross compilers are on PATH,
x86_64-windows (mingw-w64) and aarch64-linux (the GNU cross gcc) -- one .fmu for all three.

Folder names (``binaries/<folder>/``):

* FMI 3.0: the standard's platform tuples, ``x86_64-linux``, ``x86_64-windows``,
  ``aarch64-linux``.
* FMI 2.0: the standard names only ``win32 win64 linux32 linux64 darwin32 darwin64``, so
  ``linux64`` and ``win64`` for the first two.  For 64-bit ARM Linux it has no name: fmpy
  (0.3.32 and its master, ``fmpy.platform``) and FMIL look in ``linux64`` on an aarch64
  machine too, which here holds x86_64 code, and the Reference-FMUs build no FMI 2 binary
  for aarch64 at all (their CMakeLists.txt stops with "Unsupported architecture for FMI
  version < 3.0").  One folder cannot hold two architectures' libraries of the same name,
  so the FMI 2 FMU's ARM binary goes into ``aarch64-linux``, the FMI 3 tuple fmpy reports
  as ``fmpy.platform_tuple`` there: a host on ARM is pointed at it (fltrack's C host built
  for aarch64 looks there).

A platform's compiler flags are the build's CFLAGS with the platform's changes
(:func:`cflags`): none for x86_64-linux (its binary is the same bytes as a host-only
build's), for Windows no -fPIC (PE code has no such model), mingw's C99 printf
(``__USE_MINGW_ANSI_STDIO``: the messages the FMU formats read as on Linux), no
dllexport of CasADi's generated functions (``CASADI_SYMBOL_EXPORT`` empty: the DLL exports
only the FMI functions, so it clashes with no other binary in a host), libgcc linked
statically (the DLL needs only KERNEL32 and msvcrt), no link time stamp and no image base
hashed from the output path (``--disable-auto-image-base``: the build stays reproducible).
"""
import shutil
from dataclasses import dataclass


@dataclass(frozen=True)
class Platform:
    name: str          # the FMI 3 platform tuple
    cc: str            # its C compiler (the host platform's is the build's cc argument)
    fmi2_folder: str   # binaries/<this>/ of the FMI 2 FMU
    ext: str           # the shared library's extension
    drop: tuple = ()   # CFLAGS not used for it
    extra: tuple = ()  # compiler flags added to CFLAGS
    link: tuple = ()   # flags after the objects and -lm (linking only)
    package: str = ""  # the Debian package of its compiler

    def folder(self, standard):
        """binaries/<folder>/ of an FMU of FMI `standard` ("2.0" or "3.0")."""
        return self.fmi2_folder if standard.startswith("2") else self.name

    def binary(self, standard, mid):
        return f"binaries/{self.folder(standard)}/{mid}{self.ext}"


HOST = "x86_64-linux"
PLATFORMS = {p.name: p for p in (
    Platform(HOST, "gcc", "linux64", ".so", package="gcc"),
    Platform("x86_64-windows", "x86_64-w64-mingw32-gcc", "win64", ".dll", drop=("-fPIC",),
             extra=("-D__USE_MINGW_ANSI_STDIO=1", "-DCASADI_SYMBOL_EXPORT="),
             link=("-static-libgcc", "-Wl,--no-insert-timestamp",
                   "-Wl,--disable-auto-image-base"),
             package="gcc-mingw-w64-x86-64"),
    Platform("aarch64-linux", "aarch64-linux-gnu-gcc", "aarch64-linux", ".so",
             package="gcc-aarch64-linux-gnu libc6-dev-arm64-cross"),
)}


def cflags(platform, base):
    """The compiler flags of `platform` from the build's flags `base` (compiled.CFLAGS)."""
    return tuple(f for f in base if f not in platform.drop) + platform.extra


def compiler(platform, cc="gcc"):
    """The C compiler of `platform`: cc for the host platform, else its cross compiler."""
    return cc if platform.name == HOST else platform.cc


def resolve(names=None, cc="gcc"):
    """(platforms, skipped) of a build: names (platform tuples) as asked, each needing its
    compiler (a missing one is an error, CBuildError); None: the portable set, every
    platform whose compiler is on PATH, the others in skipped as (name, why).  The host
    platform comes first and is always built (its compiler missing: CBuildError)."""
    from .c_plant import CBuildError
    asked = list(PLATFORMS) if names is None else list(dict.fromkeys(names))
    unknown = [n for n in asked if n not in PLATFORMS]
    if unknown:
        raise CBuildError(f"unknown platform {unknown[0]!r}: choose from {', '.join(PLATFORMS)}")
    if HOST not in asked:
        asked.insert(0, HOST)
    out, skipped = [], []
    for n in sorted(asked, key=list(PLATFORMS).index):
        p = PLATFORMS[n]
        if shutil.which(compiler(p, cc)) is None:
            why = (f"C compiler {compiler(p, cc)!r} not found on PATH (Debian: apt-get install "
                   f"{p.package}; scripts/install-system-deps)")
            if n == HOST:
                raise CBuildError(f"C compiler {cc!r} not found on PATH: the compiled FMUs need gcc")
            if names is not None:
                raise CBuildError(f"platform {n}: {why}")
            skipped.append((n, why))
        else:
            out.append(p)
    return tuple(out), skipped


def fmu_platforms(names):
    """The platform folders an FMU's archive members `names` hold a shared library for
    (sorted), as ``fltrack check`` reports them."""
    return sorted({n.split("/")[1] for n in names if n.startswith("binaries/")
                   and n.count("/") == 2 and n.endswith((".so", ".dll", ".dylib"))})
