"""Reading results CSVs and computing the figures reported for a run."""
import csv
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

    @classmethod
    def of(cls, columns, data, path="results.csv"):
        """Results of rows already in memory (a block of a running run's rows)."""
        self = cls.__new__(cls)
        self.path = Path(path)
        self.columns = list(columns)
        self.data = data
        self.time = data[:, 0]
        return self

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


def vehicle_series(results, limits=None):
    """The per-row series of a vehicle's headline figures ({name: values}) and what the
    recorded columns allow (the layout :func:`vehicle_figures` reads): ||y||, ||o_A - o_r||,
    the commands' magnitudes, and where the plant records the applied commands
    (fltrack.studies.saturation) their magnitudes and, with limits ({applied column: [lo,
    hi]}), the rows where one sits on its limit and those where a command lies beyond its
    limit.  Each row's value depends on that row alone, so a run's rows can go
    through this in blocks (fltrack.studies.metrics)."""
    def vec(name):   # None where no component records it (a system without an exosystem)
        comps = results.components_with(name)
        return results.vector(f"{comps[0]}.{name}") if comps else None

    series, layout = {}, {"y": False, "ref": False, "force": None, "torque": False}
    o, target, ref = planar(vec("o_world"), vec("target_pos"), vec("ref_pos"))
    if o is not None and target is not None:
        series["ny"] = np.linalg.norm(o - target, axis=1)
        layout["y"] = True
    if o is not None and ref is not None:
        series["ne"] = np.linalg.norm(o - ref, axis=1)
        layout["ref"] = True
    found = commands(results)
    if found:
        _, _, force, torque = found
        if force:
            f = np.stack([results[c] for c in force], axis=1)
            if len(force) == 1 and force[0].endswith(".thrust"):   # a thrust: its sign matters
                series["thrust"] = f[:, 0]
                series["abs_thrust"] = np.abs(f[:, 0])
                layout["force"] = "thrust"
            else:
                series["abs_force"] = np.abs(f).max(axis=1)
                series["force_norm"] = np.linalg.norm(f, axis=1)
                layout["force"] = "force"
        if torque:
            tau = np.stack([results[c] for c in torque], axis=1)
            series["abs_torque"] = np.abs(tau).max(axis=1)
            series["torque_norm"] = np.linalg.norm(tau, axis=1)
            layout["torque"] = True
        _applied_series(results, force, torque, limits or {}, series, layout)
    return series, layout


#: the note of a vehicle's figures without ref_pos recorded
NO_REF_NOTE = ("max ||o_A - o_r|| not computed: no component records ref_pos (the exosystem's "
               "optional reference output: absent from its FMU)")


def _applied_series(results, force, torque, limits, series, layout):
    """The applied commands' series (a group counts where each of its elements' applied
    value is recorded): peaks; with limits the rows at a limit and those commanding beyond
    one.  (Not "commanded != applied": where the applied outputs close an algebraic loop
    the master solves it to a tolerance, and the two differ by ~1e-12 inside the box.)"""
    from .saturation import applied_columns, at_limit, beyond_limit
    beyond = at = None
    layout["applied"] = {}
    for kind, cols in (("force", force), ("torque", torque)):
        applied = applied_columns(results, cols) if cols else []
        if not applied or None in applied:
            continue
        a = np.stack([results[c] for c in applied], axis=1)
        c = np.stack([results[c] for c in cols], axis=1)
        if kind == "force" and layout["force"] == "thrust":
            series["thrust_applied"] = a[:, 0]
            series["abs_thrust_applied"] = np.abs(a[:, 0])
        else:
            series[f"abs_{kind}_applied"] = np.abs(a).max(axis=1)
        layout["applied"][kind] = applied
        for k, col in enumerate(applied):
            if col in limits:
                hit, out = at_limit(a[:, k], limits[col]), beyond_limit(c[:, k], limits[col])
                at = hit if at is None else at | hit
                beyond = out if beyond is None else beyond | out
    if at is not None:
        series["at_limit"] = at.astype(float)
        series["beyond_limit"] = beyond.astype(float)
        layout["at_limit"] = True


def vehicle_figures(m, layout):
    """The headline figures of a vehicle's run from the running reductions m
    (fltrack.studies.metrics.RunMetrics) of :func:`vehicle_series`."""
    last = m.last
    out = {"t_end": float(m._t_end), "rows": int(m.rows)}
    if layout["y"]:
        out.update({f"max_norm_y_last_{last:g}s": float(m.tail_max("ny")),
                    "max_norm_y": float(m.acc("ny").max),
                    "final_norm_y": float(m.acc("ny").final)})
    notes = []
    if layout["ref"]:
        out.update({f"max_norm_oA_minus_or_last_{last:g}s": float(m.tail_max("ne")),
                    "final_norm_oA_minus_or": float(m.acc("ne").final)})
    elif layout["y"]:
        # o_r is the exosystem's reference point, an optional (diagnostics) output: no other
        # recorded signal equals it in general (the target is o_V + R_V b_V), so skipped
        notes.append(NO_REF_NOTE)
    if layout["force"] == "thrust":
        out["peak_thrust"] = float(m.acc("abs_thrust").max)
        out["min_thrust"] = float(m.acc("thrust").min)
    elif layout["force"] == "force":
        out["peak_force"] = float(m.acc("abs_force").max)
        out["peak_force_norm"] = float(m.acc("force_norm").max)
    if layout["torque"]:
        out["peak_torque"] = float(m.acc("abs_torque").max)
        out["peak_torque_norm"] = float(m.acc("torque_norm").max)
    applied = layout.get("applied", {})
    if "force" in applied:
        if layout["force"] == "thrust":
            out["peak_thrust_applied"] = float(m.acc("abs_thrust_applied").max)
            out["min_thrust_applied"] = float(m.acc("thrust_applied").min)
        else:
            out["peak_force_applied"] = float(m.acc("abs_force_applied").max)
    if "torque" in applied:
        out["peak_torque_applied"] = float(m.acc("abs_torque_applied").max)
    if layout.get("at_limit"):
        out["rows_at_limit"] = int(m.acc("at_limit").sum)
        out["rows_beyond_limit"] = int(m.acc("beyond_limit").sum)
    if notes:
        out["notes"] = notes
    return out


def agents_of(results):
    """[(agent, plant, exosystem, controller)] of a formation's results, in recorded order
    (the generator names them <agent>_plant etc.; the first is the leader)."""
    plants = [c.split(".", 1)[0] for c in results.columns if c.endswith(".o_world[1]")]
    out = []
    for p in plants:
        agent = p[: -len("_plant")] if p.endswith("_plant") else p
        out.append((agent, p, f"{agent}_exosystem", f"{agent}_controller"))
    return out


def formation_metrics(results):
    """Shape error, each agent's ||y||, minimum distance between vehicles, as arrays."""
    agents = agents_of(results)
    _, p0, e0, _ = agents[0]
    o = {a: results.vector(f"{p}.o_world") for a, p, _, _ in agents}
    d = o[agents[0][0]].shape[1]     # 2: a planar vehicle's formation (the exosystem's z = 0)
    b = {a: (results.vector(f"{e}.vs_offset") if f"{e}.vs_offset[1]" in results
             else np.zeros((len(results.time), 3))) for a, _, e, _ in agents}
    lead = agents[0][0]
    if f"{e0}.vs_R[1,1]" in results:
        R = np.stack([results[f"{e0}.vs_R[{i},{j}]"] for i in (1, 2, 3) for j in (1, 2, 3)],
                     axis=1).reshape(-1, 3, 3)
    else:
        R = np.broadcast_to(np.eye(3), (len(results.time), 3, 3))
    shape = np.zeros(len(results.time))
    for a, *_ in agents[1:]:
        want = np.einsum("nij,nj->ni", R, b[a] - b[lead])[:, :d]
        shape = np.maximum(shape, np.linalg.norm((o[a] - o[lead]) - want, axis=1))
    ys = {a: np.linalg.norm(o[a] - results.vector(f"{e}.target_pos")[:, :d], axis=1)
          for a, _, e, _ in agents}
    P = np.stack([o[a] for a, *_ in agents], axis=1)                # (n, agents, d)
    D = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=3)
    D[:, np.arange(len(agents)), np.arange(len(agents))] = np.inf
    return {"agents": [a for a, *_ in agents], "shape": shape, "y": ys,
            "min_distance": D.min(axis=(1, 2)), "positions": P,
            # the reference o_r: an optional exosystem output (None where not recorded)
            "reference": (results.vector(f"{e0}.ref_pos")[:, :d]
                          if f"{e0}.ref_pos[1]" in results else None)}
