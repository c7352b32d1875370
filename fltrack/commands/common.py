"""What the commands of ``fltrack`` (fltrack/cli.py) share: their output folders and files,
printing that survives a closed stdout, the progress line, the isolation options."""
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from ..blocks import built_by_fltrack, not_found
from ..master import MasterError
from ..studies.console import RunProgress, end_line


#: the files a run writes into its folder (fltrack.studies.run, .plots): what --force replaces
RUN_OUTPUTS = ("results.csv", "summary.json", "error.txt", "adaptive_steps.csv", "path3d.png",
               "path2d.png", "errors.png", "attitude.png", "inputs.png", "formation_paths.png",
               "formation_errors.png", "formation_min_distance.png", "formation.gif",
               "results.columns.json", "report.md", "report.html")


def fresh_folder(out, names, force, remove=True):
    """fltrack.studies.output.fresh_folder: an earlier run's outputs refused unless force
    (with remove=False they are left for the run to replace: fltrack.studies.run)."""
    from ..studies.output import fresh_folder
    fresh_folder(out, names, force, remove=remove)


def output_folder(given, default) -> Path:
    """The output folder of --out (given; None: the default), refused with a one-line
    error when it is empty or names something that is not a folder."""
    if given is None:
        return Path(default)
    if not given.strip():   # (the command line refuses it first: fltrack.cli.main)
        raise MasterError(f"--out {given!r}: an empty name; name a folder" + (
            f", or leave --out out for the default ({default})" if default else ""))
    out = Path(given)
    if out.exists() and not out.is_dir():
        from ..blocks import kind_of
        raise MasterError(f"--out {out} is {kind_of(out)}, not a folder; name a folder "
                          "(created if missing)")
    return out


def fresh_file(path, force):
    if path.exists() and not force:
        raise MasterError(f"{path} exists: pass --force to replace it, or --out another file")


def say(*args):
    """print, surviving a closed stdout (``fltrack run ... | head``): the rest of the output
    then goes nowhere and the run goes on.  An open progress line is ended first."""
    end_line()
    try:
        print(*args)
        sys.stdout.flush()
    except OSError:   # a closed pipe (EPIPE), a terminal that hung up (EIO)
        stdout_gone()


def stdout_gone():
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())   # also silences the flush at exit
    os.close(devnull)


def warn(*args):
    """print to stderr (errors, warnings), the progress line ended first."""
    end_line()
    print(*args, file=sys.stderr)


def progress():
    """A run's progress display on stderr (fltrack.studies.console.RunProgress: in place on
    a terminal, a line every 10 % or 10 s otherwise)."""
    return RunProgress()


@contextmanager
def study_folder(out):
    """A study's output folder, locked; an interruption (or another error stopping the
    study) leaves its message in error.txt there."""
    from ..master.interrupts import received, second_signal_cleanup
    from ..studies.output import locked, write_text

    def interrupted(line):   # a second signal's cleanup (fltrack.master.interrupts)
        line(f"  writing {out / 'error.txt'}")
        write_text(out / "error.txt", f"interrupted ({', then '.join(received())}): stopped at "
                   "once on the second signal\n", lambda _: None)
    with locked(out, say), second_signal_cleanup(interrupted):
        (out / "error.txt").unlink(missing_ok=True)
        try:
            yield
        except MasterError as exc:
            write_text(out / "error.txt", f"{exc}\n", warn)
            raise


def fmus_in(target, command):
    """The .fmu files a check/validate command works on (a folder searched recursively, or
    one file), or an error message."""
    target = Path(target)
    if not target.exists():
        return None, f"{command}: {not_found(target)}"
    if target.is_file():
        return [target], None
    if not target.is_dir():
        from ..blocks import kind_of
        return None, f"{command}: {target} is {kind_of(target)}, not an FMU file or a folder"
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


def _tag(value) -> str:
    """A number or a word as a folder-name part: 0.005 -> '0.005', 'Radau' -> 'radau'."""
    return f"{value:g}" if isinstance(value, float) else str(value).lower()


def default_folder(name: str, kind: str, args, defaults: dict | None = None) -> "Path":
    """The default output folder of a command on the scenario `name`: results/<name> plus
    the kind ('' for fltrack run, 'me', 'adaptive', 'verify', 'convergence') plus a part for
    every option given away from its default, so that two different runs never share a
    folder by default (results/case_iii, results/case_iii-me, results/case_iii-me-radau,
    results/case_iii-h0.005-set-1a2b3c4d, results/case_iii-verify-richardson).  defaults:
    {option: its default} of the options that name the run (absent or equal: no part)."""
    import hashlib
    from ..blocks import RESULTS_DIR
    parts = [name] + ([kind] if kind else [])
    for option, default in (defaults or {}).items():
        value = getattr(args, option, None)
        if value is None or value == default or value is False:
            continue
        if option == "steps":
            parts.append("steps-" + "_".join(_tag(float(v)) for v in value))
        elif isinstance(value, (list, tuple)):   # --set, --no-feedthrough: a hash of the set
            text = "\n".join(sorted(map(str, value))).encode()
            parts.append(f"{option.replace('_', '-')}-{hashlib.sha256(text).hexdigest()[:8]}")
        elif value is True:
            parts.append(option.replace("_", "-"))
        else:
            parts.append(f"{_PREFIX.get(option, option.replace('_', '-') + '-')}{_tag(value)}")
    return RESULTS_DIR / "-".join(parts)


#: the folder-name prefix of an option's value (default: the option's name and a dash)
_PREFIX = {"step": "h", "stop_time": "t", "output_interval": "oi", "method": "",
           "algorithm": "", "reference": "", "instances": "", "feedthrough": "ft-"}
