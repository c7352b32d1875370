"""Output folders: one run at a time (:func:`locked`), and files written so that a failure
to write becomes a named error (:func:`write_text`).

The lock is a file ``.fltrack.lock`` in the folder, created with O_EXCL and holding the
holder's pid, host, start time and command.  A second run on the folder is refused with a
MasterError naming that holder; a lock left by a process that no longer exists (same host,
pid gone: a run killed with SIGKILL, a power cut) is stale and taken over, with a note.  A
lock from another host cannot be checked and is always respected (remove it by hand when
that run is known to be gone).
"""
import json
import os
import socket
import sys
import time as _time
from contextlib import contextmanager
from pathlib import Path

from ..master import MasterError
from ..master.interrupts import second_signal_cleanup
from ..master.rows import write_error

LOCK = ".fltrack.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # exists, another user's
        return True
    return True


def _holder(text: str) -> dict:
    try:
        h = json.loads(text)
        return h if isinstance(h, dict) else {}
    except ValueError:
        return {}


def _in_use(folder, holder) -> MasterError:
    if not isinstance(holder.get("pid"), int) or not holder.get("host"):
        # no pid and host: not a lock fltrack wrote whole (a run writes them at once)
        return MasterError(
            f"output folder {folder}: its lock {Path(folder) / LOCK} names no run (no pid and "
            "host: not a lock fltrack wrote, or one cut short); if no run uses the folder, "
            "remove that file, or choose another --out")
    return MasterError(
        f"output folder {folder} is in use by another run: pid {holder.get('pid')} on host "
        f"{holder.get('host')}, started {holder.get('started', '?')} "
        f"({holder.get('command', '?')}); wait for it to end, or choose another --out (if that "
        f"run is gone, remove {Path(folder) / LOCK})")


def _stale(holder) -> bool:
    """A lock of a process of this host that no longer runs."""
    pid = holder.get("pid")
    return isinstance(pid, int) and holder.get("host") == socket.gethostname() and not _alive(pid)


def refuse_if_in_use(folder):
    """MasterError naming the holder if a live run holds the folder's lock (checked before
    a command looks at or replaces the folder's earlier outputs)."""
    try:
        holder = _holder((Path(folder) / LOCK).read_text())
    except OSError:
        return
    if not _stale(holder):
        raise _in_use(folder, holder)


def fresh_folder(out, names, force, what="an earlier run", remove=True):
    """Refuse a folder holding the outputs (names) of `what` unless force; with force,
    remove those outputs (only those) so that nothing of the earlier run is left beside the
    new one -- or, with remove=False, leave them for the run to replace (:func:`set_aside`,
    once every check of the run has passed).  A folder another live run holds is refused
    first, naming that run."""
    out = Path(out)
    refuse_if_in_use(out)
    old = [out / n for n in names if (out / n).exists()]
    if old and not force:
        raise MasterError(f"{out} holds the results of {what} ("
                          f"{', '.join(p.name for p in old)}): pass --force to replace them, "
                          "or --out another folder")
    for p in old if remove else ():
        p.unlink()


#: where a run keeps the earlier outputs it replaces until it has written its first row
REPLACED = ".fltrack-replaced"


def has_row(csv_path) -> bool:
    """True if the CSV holds a row beyond its header (read up to its second line end)."""
    try:
        with open(csv_path, "rb") as fh:
            lines = 0
            while chunk := fh.read(1 << 16):
                lines += chunk.count(b"\n")
                if lines >= 2:
                    return True
    except OSError:
        return False
    return False


def _move(names, src, dst):
    for n in names:
        if (src / n).exists():
            os.replace(src / n, dst / n)


def _drop(folder):
    import shutil
    shutil.rmtree(folder)


def set_aside(out, names, log=lambda line: None) -> list:
    """Under the folder's lock, before a run writes: move the earlier outputs (names) of
    the folder into its REPLACED subfolder, so that a run that ends before its first row
    can put them back (:func:`settle`).  A REPLACED folder left by a run killed outright is
    settled first: dropped if that run had written a row (its results replaced the earlier
    ones), else put back.  Returns the names set aside."""
    out = Path(out)
    keep = out / REPLACED
    if not names:
        return []
    try:
        if keep.is_dir():
            stepped = has_row(out / "results.csv")
            log(f"  note: {keep} holds the outputs an interrupted run was replacing; "
                + ("dropped (that run had written rows)" if stepped else "put back (that run "
                   "wrote no row)"))
            if not stepped:   # that run's own files say nothing: the earlier ones back
                for n in names:
                    (out / n).unlink(missing_ok=True)
                _move(names, keep, out)
            _drop(keep)
        old = [n for n in names if (out / n).exists()]
        if old:
            keep.mkdir()
            _move(old, out, keep)
    except OSError as exc:
        raise write_error(keep, exc) from None
    return old


def settle(out, earlier, names, log=lambda line: None) -> bool:
    """After a run (or its failure): the earlier outputs set aside are dropped if the run
    wrote a row, else the run's own outputs are removed and the earlier ones put back
    (True).  A failure to do so is a warning (the files stay where they are)."""
    out = Path(out)
    keep = out / REPLACED
    if not earlier or not keep.is_dir():
        return False
    try:
        if has_row(out / "results.csv"):
            _drop(keep)
            return False
        for n in names:
            (out / n).unlink(missing_ok=True)
        _move(earlier, keep, out)
        _drop(keep)
    except OSError as exc:
        log(f"  warning: {write_error(keep, exc)}")
        return False
    log(f"  the run wrote no row: the earlier results in {out} are kept")
    return True


@contextmanager
def locked(folder, log=lambda line: None):
    """Hold the folder's lock for the scope (creating the folder).  MasterError if another
    live run holds it."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(folder, exc) from None
    path = folder / LOCK
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "started": _time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": " ".join(sys.argv)}
    for attempt in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                holder = _holder(path.read_text())
            except FileNotFoundError:   # released meanwhile
                continue
            if _stale(holder) and attempt == 0:
                log(f"  note: removed the stale lock of pid {holder['pid']} (started "
                    f"{holder.get('started', '?')}, no longer running) from {folder}")
                path.unlink(missing_ok=True)
                continue
            raise _in_use(folder, holder)
        except OSError as exc:
            raise write_error(folder, exc) from None
        else:
            break
    else:
        raise MasterError(f"output folder {folder}: could not take the lock {path}")
    try:
        try:
            os.write(fd, (json.dumps(me) + "\n").encode())
        except OSError as exc:
            os.close(fd)
            path.unlink(missing_ok=True)
            raise write_error(path, exc) from None
        os.close(fd)
        with second_signal_cleanup(lambda say: _release(path, me, say)):
            yield path
    finally:
        _release(path, me)


def _release(path, me, say=None):
    """Remove the lock if it is still this process's (say: the line of a second signal's
    cleanup, fltrack.master.interrupts)."""
    try:
        if _holder(path.read_text()).get("pid") == me["pid"]:
            if say is not None:
                say(f"  releasing the lock {path}")
            path.unlink()
    except OSError:
        pass


def reserve(path, text: str, size: int):
    """Write text padded with spaces to size bytes: the room that :func:`write_text` reuses
    when the disk is full by the time the file's real content is known (a run's summary and
    error message; JSON and text readers ignore the trailing blanks)."""
    data = text.encode()
    try:
        Path(path).write_bytes(data + b" " * max(0, size - len(data) - 1) + b"\n")
    except OSError as exc:
        try:
            Path(path).unlink(missing_ok=True)
        except OSError:
            pass
        raise write_error(path, exc) from None


def write_text(path, text: str, warn=None):
    """Write a whole text file (a new file renamed over the old one); when there is no room
    for the new one, in place over the old one if that is large enough (see
    :func:`reserve`).  An OSError becomes a MasterError naming the file (or, with warn
    given, a line passed to warn and False returned)."""
    path = Path(path)
    data = text.encode()
    tmp = path.with_name(path.name + ".part")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
        return True
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        try:
            if path.stat().st_size >= len(data):
                with open(path, "r+b") as fh:   # the blocks are there already
                    fh.write(data)
                    fh.truncate()
                return True
        except OSError:
            pass
        err = write_error(path, exc)
        if warn is None:
            raise err from None
        warn(f"warning: {err}")
        return False

