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
import os
import subprocess
import sys
from pathlib import Path

from .c_host import CHostError, libpython_path
# shared with libcosim_ecos.py (re-exported: the documented names of this module)
from .ecos_binaries import EcosCliError, ecos_program, ensure_executable, ssp_needs_libpython  # noqa: F401


def command(args, log=lambda line: None):
    """(argv, env) that run ``ecos args`` with libpython preloaded, unless the SSP of
    ``--path`` has no FMU that needs it (ecos_binaries.ssp_needs_libpython: the compiled set)."""
    exe = ecos_program("ecos", log)
    ecos_program("proxyfmu", log)
    args = list(args)
    if "--path" in args[:-1]:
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
