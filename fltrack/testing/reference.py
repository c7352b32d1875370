"""Reference values tests compare with: the response of a linear system in companion form,
staircase inputs, the decay of a formation's consensus error, the gap of a CSV to a reference
run."""

import numpy as np


def companion(a):
    """State matrix of y_I^(n) + a_(n-1) y_I^(n-1) + ... + a0 y_I = 0 for (y_I, y, y', ...)
    with a = (a0, ..., a_(n-1)): n = 5 for the quadrotor, 3 for a relative-degree-2 vehicle."""
    n = len(a)
    A = np.zeros((n, n))
    A[:n - 1, 1:] = np.eye(n - 1)
    A[n - 1] = [-c for c in a]
    return A


def linear_response(a, init, times):
    """y(t) of the closed-loop linear error dynamics from (y_I, y, y', ...)(0) = init."""
    from scipy.linalg import expm
    A = companion(a)
    times = np.asarray(times, float)
    steps = np.diff(times)
    if len(times) > 2 and np.abs(steps - steps[0]).max() <= 1e-9 * max(1.0, abs(steps[0])):
        # a uniform grid (a co-simulation's rows): one transition matrix, stepped along it
        # (rounding grows ~1e-16 a step; one expm per point took seconds for 8000 rows)
        phi = expm(A * steps[0])
        z = expm(A * times[0]) @ np.asarray(init, float)
        out = np.empty(len(times))
        for k in range(len(times)):
            out[k] = z[1]
            z = phi @ z
        return out
    return np.array([(expm(A * t) @ init)[1] for t in times])


def staircase(inp):
    """A sampled input table (structured array with 'time') as a zero-order hold: fmpy treats
    the duplicated time stamps as input events (it stops, applies the new value, resets
    CVode), so Model Exchange sees exactly the held inputs.  (With the plain table fmpy
    applies continuous inputs only at output points and does not reset CVode, which makes
    the input timing solver-dependent.)"""
    out = np.zeros(2 * len(inp) - 1, dtype=inp.dtype)
    out[0::2] = inp
    out[1::2] = inp[:-1]
    out["time"][1::2] = inp["time"][1:]
    return out


#: formations: the closest pair of vehicles stays above this [m], half the 10 m spacing
#: (system_tests/test_formation.py, docs/formation.md)
FORMATION_SAFETY = 5.0


def check_consensus_decay(t, shape, final):
    """A formation's shape error decays at least like e^(-0.25 t) (the virtual structure's
    slowest mode, real part -0.25, once the followers' estimates have converged) from its
    value at 10 s, with a factor 2 of margin for the oscillating envelope, and is below
    final over the last 10 s (t >= 30 s)."""
    import numpy as np
    s10 = shape[np.argmin(np.abs(t - 10.0))]
    after = t >= 10.0
    bound = 2.0 * s10 * np.exp(-0.25 * (t[after] - 10.0))
    assert np.all(shape[after] <= bound + 1e-4), (shape[after] / bound).max()
    assert shape[t >= 30.0].max() < final


def csv_gap(csv_path, reference):
    """(rows without the header, column names without time, max |value - reference[name]|
    over every column and row) of a CSV written by another host (the C host) against a run's
    columns (reference[name]: an array, e.g. fltrack.studies.results.Results)."""
    import csv
    with open(csv_path, newline="") as fh:
        rows = list(csv.reader(fh))
    cols, worst = rows[0], 0.0
    for j, name in enumerate(cols[1:], start=1):
        got = np.array([float(r[j]) for r in rows[1:]])
        worst = max(worst, float(np.max(np.abs(got - reference[name]))))
    return rows[1:], cols[1:], worst
