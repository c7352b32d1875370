"""Reading results CSVs and computing the figures reported for a run."""
import csv
import math
from pathlib import Path

import numpy as np


class Results:
    """A results CSV as columns: ``r["plant.o_world[1]"]`` is a numpy array."""

    def __init__(self, path):
        self.path = Path(path)
        with open(self.path, newline="") as fh:
            reader = csv.reader(fh)
            self.columns = next(reader)
            rows = [[float(x) for x in row] for row in reader]
        self.data = np.array(rows, float).reshape(len(rows), len(self.columns))
        self.time = self.data[:, 0]

    def __getitem__(self, name):
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"{self.path.name} has no column {name!r}") from None

    def __contains__(self, name):
        return name in self.columns

    def vector(self, name):
        """(n, 3) array of name[1..3]."""
        return np.stack([self[f"{name}[{i}]"] for i in (1, 2, 3)], axis=1)

    def components_with(self, variable):
        return sorted({c.split(".", 1)[0] for c in self.columns
                       if "." in c and c.split(".", 1)[1].startswith(variable + "[")})


def find(results, variable):
    """'component.variable' of the first component recording variable (a vector name)."""
    comps = results.components_with(variable)
    if not comps:
        raise KeyError(f"{results.path.name}: no component records {variable}")
    return f"{comps[0]}.{variable}"


def summary(results, last=10.0):
    """Headline figures of a quadrotor run: max ||y|| over the last `last` seconds, peak
    thrust and torque, final errors."""
    t = results.time
    out = {"t_end": float(t[-1]), "rows": int(len(t))}
    o = results.vector(find(results, "o_world"))
    target = results.vector(find(results, "target_pos"))
    ref = results.vector(find(results, "ref_pos"))
    y = o - target
    ny = np.linalg.norm(y, axis=1)
    ne = np.linalg.norm(o - ref, axis=1)
    tail = t >= t[-1] - last - 1e-9
    out.update({
        f"max_norm_y_last_{last:g}s": float(ny[tail].max()),
        "max_norm_y": float(ny.max()),
        f"max_norm_oA_minus_or_last_{last:g}s": float(ne[tail].max()),
        "final_norm_y": float(ny[-1]),
        "final_norm_oA_minus_or": float(ne[-1]),
    })
    thrust = [c for c in results.columns if c.endswith(".thrust")]
    if thrust:
        f = results[thrust[0]]
        out["peak_thrust"] = float(np.abs(f).max())
        out["min_thrust"] = float(f.min())
    torque = [c for c in results.columns if ".torque_body[" in c and c.split(".")[0] ==
              (thrust[0].split(".")[0] if thrust else c.split(".")[0])]
    if torque:
        tau = np.stack([results[c] for c in torque], axis=1)
        out["peak_torque"] = float(np.abs(tau).max())
        out["peak_torque_norm"] = float(np.linalg.norm(tau, axis=1).max())
    return {k: (round(v, 12) if isinstance(v, float) and math.isfinite(v) else v)
            for k, v in out.items()}
