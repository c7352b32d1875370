"""What the commands of ``fltrack`` (fltrack/cli.py) share: their output folders and files,
printing that survives a closed stdout, the progress line, the isolation options."""
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from ..blocks import built_by_fltrack, not_found
from ..master import MasterError


#: the files a run writes into its folder (fltrack.studies.run, .plots): what --force replaces
RUN_OUTPUTS = ("results.csv", "summary.json", "error.txt", "adaptive_steps.csv", "path3d.png",
               "path2d.png", "errors.png", "inputs.png", "formation_paths.png", "formation_errors.png",
               "formation_min_distance.png", "formation.gif")


def fresh_folder(out, names, force):
    """fltrack.studies.output.fresh_folder: an earlier run's outputs refused unless force."""
    from ..studies.output import fresh_folder
    fresh_folder(out, names, force)


def fresh_file(path, force):
    if path.exists() and not force:
        raise MasterError(f"{path} exists: pass --force to replace it, or --out another file")


def say(*args):
    """print, surviving a closed stdout (``fltrack run ... | head``): the rest of the output
    then goes nowhere and the run goes on."""
    try:
        print(*args)
        sys.stdout.flush()
    except BrokenPipeError:
        stdout_gone()


def stdout_gone():
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())   # also silences the flush at exit
    os.close(devnull)


def progress(t, stop, wall):
    sys.stderr.write(f"\r  t = {t:8.3f} s of {stop:g} s ({100.0 * t / stop:5.1f} %), "
                     f"{wall:6.2f} s wall")
    if t >= stop:
        sys.stderr.write("\n")
    sys.stderr.flush()


@contextmanager
def study_folder(out):
    """A study's output folder, locked; an interruption (or another error stopping the
    study) leaves its message in error.txt there."""
    from ..studies.output import locked, write_text
    with locked(out, say):
        (out / "error.txt").unlink(missing_ok=True)
        try:
            yield
        except MasterError as exc:
            write_text(out / "error.txt", f"{exc}\n", lambda line: print(line, file=sys.stderr))
            raise


def fmus_in(target, command):
    """The .fmu files a check/validate command works on (a folder searched recursively, or
    one file), or an error message."""
    target = Path(target)
    if not target.exists():
        return None, f"{command}: {not_found(target)}"
    if target.is_file():
        return [target], None
    fmus = sorted(target.rglob("*.fmu"))
    if not fmus:
        hint = ": run 'fltrack build' first" if built_by_fltrack(target) else ""
        return None, f"{command}: no .fmu files in {target}{hint}"
    return fmus, None


def isolation_options(args):
    """The [coupling] entries of --isolate and --call-timeout."""
    out = {"isolate": True} if args.isolate else {}
    if args.call_timeout is not None:
        out["call_timeout"] = args.call_timeout
    return out
