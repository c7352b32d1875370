"""Reading results CSVs and computing the figures reported for a run."""
import csv
import math
import warnings
from pathlib import Path

import numpy as np


class IncompleteRowWarning(UserWarning):
    """A results file ends in the middle of a row (a run killed, a disk full)."""


class Results:
    """A results CSV as columns: ``r["plant.o_world[1]"]`` is a numpy array.

    A file that ends in the middle of a row (no line end after its last row, or a last row
    with too few fields: what a writer killed mid-row or a full disk leaves) is read without
    that row, with an :class:`IncompleteRowWarning`; a bad row anywhere else is a ValueError
    naming its line."""

    def __init__(self, path):
        self.path = Path(path)
        with open(self.path, newline="") as fh:
            text = fh.read()
        lines = text.splitlines()
        if not lines:
            raise ValueError(f"{self.path}: empty file (no header)")
        self.columns = next(csv.reader(lines[:1]))
        body = lines[1:]
        if body and not text.endswith(("\n", "\r")):
            self._torn(len(lines), "the file ends without a line end")
            body = body[:-1]
        rows = []
        n = len(self.columns)
        reader = csv.reader(body)
        for k in range(len(body)):
            try:
                row = next(reader)
                if len(row) != n:
                    raise ValueError(f"{len(row)} fields, the header has {n}")
                rows.append([float(x) for x in row])
            except (ValueError, csv.Error) as exc:
                if k == len(body) - 1:
                    self._torn(k + 2, str(exc))
                    break
                raise ValueError(f"{self.path}, line {k + 2}: {exc}") from None
        self.data = np.array(rows, float).reshape(len(rows), len(self.columns))
        self.time = self.data[:, 0]

    def _torn(self, line, why):
        warnings.warn(f"{self.path}: line {line} is an incomplete row ({why}): ignored",
                      IncompleteRowWarning, stacklevel=3)

    def __getitem__(self, name):
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"{self.path.name} has no column {name!r}") from None

    def __contains__(self, name):
        return name in self.columns

    def vector(self, name):
        """(n, k) array of name[1..k], k the recorded elements (3 for the quadrotor's
        vectors, 2 for a planar vehicle's)."""
        k = 1
        while f"{name}[{k + 1}]" in self.columns:
            k += 1
        return np.stack([self[f"{name}[{i}]"] for i in range(1, k + 1)], axis=1)

    def group(self, component, group):
        """The columns of one of a component's variable groups: [component.group] for a
        scalar, else component.group[1], [2], ... (vectors) or [i,j] (matrices) in the
        recorded order; [] if not recorded."""
        if f"{component}.{group}" in self.columns:
            return [f"{component}.{group}"]
        return [c for c in self.columns if c.startswith(f"{component}.{group}[")]

    def components_with(self, variable):
        return sorted({c.split(".", 1)[0] for c in self.columns
                       if "." in c and c.split(".", 1)[1].startswith(variable + "[")})


def find(results, variable):
    """'component.variable' of the first component recording variable (a vector name)."""
    comps = results.components_with(variable)
    if not comps:
        raise KeyError(f"{results.path.name}: no component records {variable}")
    return f"{comps[0]}.{variable}"


def planar(o, *others):
    """o and the others cut to o's number of elements: a planar vehicle's 2-vector
    positions against the exosystem's 3-vectors (z = 0 in 2D) compare their first two
    elements (None stays None)."""
    d = o.shape[1] if o is not None else None
    return (o, *(None if x is None or d is None else x[:, :d] for x in others))


def commands(results):
    """(vehicle, component, force columns, torque columns) of the commands recorded: for the
    first vehicle of the table (fltrack/ssp/vehicles.py) and the first component recording
    its force and torque groups (either, if no component records both); None if no
    vehicle's commands are recorded."""
    from ..ssp.vehicles import VEHICLES
    either = None
    comps = sorted({c.split(".", 1)[0] for c in results.columns if "." in c})
    for v in VEHICLES.values():
        for comp in comps:
            force, torque = results.group(comp, v.force), results.group(comp, v.torque)
            if force and torque:
                return v, comp, force, torque
            if (force or torque) and either is None:
                either = (v, comp, force, torque)
    return either


def summary(results, last=10.0):
    """Headline figures of a vehicle's run: max ||y|| over the last `last` seconds, peak
    force (a thrust: peak and minimum) and torque, final errors."""
    t = results.time
    out = {"t_end": float(t[-1]), "rows": int(len(t))}
    tail = t >= t[-1] - last - 1e-9

    def vec(name):   # None where no component records it (a system without an exosystem)
        comps = results.components_with(name)
        return results.vector(f"{comps[0]}.{name}") if comps else None

    o, target, ref = planar(vec("o_world"), vec("target_pos"), vec("ref_pos"))
    if o is not None and target is not None:
        ny = np.linalg.norm(o - target, axis=1)
        out.update({f"max_norm_y_last_{last:g}s": float(ny[tail].max()),
                    "max_norm_y": float(ny.max()), "final_norm_y": float(ny[-1])})
    notes = []
    if o is not None and ref is not None:
        ne = np.linalg.norm(o - ref, axis=1)
        out.update({f"max_norm_oA_minus_or_last_{last:g}s": float(ne[tail].max()),
                    "final_norm_oA_minus_or": float(ne[-1])})
    elif o is not None and target is not None:
        # o_r is the exosystem's reference point, an optional (diagnostics) output: no other
        # recorded signal equals it in general (the target is o_V + R_V b_V), so skipped
        notes.append("max ||o_A - o_r|| not computed: no component records ref_pos (the "
                     "exosystem's optional reference output: absent from its FMU)")
    found = commands(results)
    if found:
        _, _, force, torque = found
        if force:
            f = np.stack([results[c] for c in force], axis=1)
            if len(force) == 1 and force[0].endswith(".thrust"):   # a thrust: its sign matters
                out["peak_thrust"] = float(np.abs(f).max())
                out["min_thrust"] = float(f.min())
            else:
                out["peak_force"] = float(np.abs(f).max())
                out["peak_force_norm"] = float(np.linalg.norm(f, axis=1).max())
        if torque:
            tau = np.stack([results[c] for c in torque], axis=1)
            out["peak_torque"] = float(np.abs(tau).max())
            out["peak_torque_norm"] = float(np.linalg.norm(tau, axis=1).max())
    if notes:
        out["notes"] = notes
    return {k: (round(v, 12) if isinstance(v, float) and math.isfinite(v) else v)
            for k, v in out.items()}
