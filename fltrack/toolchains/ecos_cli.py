"""The ``ecos`` command-line program of the ecospy wheel, runnable as documented.

Two things stand between ``pip install ecospy`` and a working ``ecos simulate`` on fltrack's
FMUs, and both are handled here for any user, not by hand:

* the wheel installs ``ecospy/binaries/ecos`` (and its helper ``proxyfmu``) without the
  execute bit (wheels do not record file modes; ecospy 0.7.2 measured: mode 0644), so the
  program cannot be started: :func:`ecos_program` adds the bit where it is missing (and
  says so, or names the file if it may not);
* it is a C++ executable that does not link libpython, which pythonfmu's FMU binary needs
  in the process: :func:`main` runs it with this interpreter's libpython preloaded
  (``LD_PRELOAD``, see docs/toolchains.md section 3).

    .venv/bin/python -m fltrack.toolchains.ecos_cli simulate --path results/case_iii.ssp \\
        --stepSize 0.01 --stopTime 40.005 --parameterSet quadrotor

Every argument goes to ``ecos`` unchanged; the exit status is its exit status.
"""
import importlib.util
import os
import stat
import subprocess
import sys
from pathlib import Path

from .c_host import CHostError, libpython_path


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


def command(args, log=lambda line: None):
    """(argv, env) that run ``ecos args`` with libpython preloaded, unless the SSP of
    ``--path`` has no FMU that needs it (libcosim_ecos.ssp_needs_libpython: the compiled set)."""
    exe = ecos_program("ecos", log)
    ecos_program("proxyfmu", log)
    args = list(args)
    if "--path" in args[:-1]:
        from .libcosim_ecos import ssp_needs_libpython
        path = Path(args[args.index("--path") + 1])
        if path.exists() and not ssp_needs_libpython(path):
            return [str(exe), *args], {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    try:
        lib = libpython_path()
    except CHostError as exc:
        raise EcosCliError(str(exc)) from None
    env = dict(os.environ)
    env["LD_PRELOAD"] = " ".join(p for p in (str(lib), env.get("LD_PRELOAD", "")) if p)
    return [str(exe), *args], env


def main(argv=None):
    try:
        cmd, env = command(sys.argv[1:] if argv is None else argv,
                           log=lambda line: print(line, file=sys.stderr))
    except EcosCliError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return subprocess.run(cmd, env=env).returncode


if __name__ == "__main__":
    sys.exit(main())
