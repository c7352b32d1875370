"""The streamed headline figures (fltrack.studies.metrics) against the figures computed from
the whole arrays at once, written out here independently (the formulas metrics.summary and
run.formation_summary used before the figures were streamed: a CSV read back whole).

Equality is exact (==, not a tolerance): each row's value depends on that row alone, and a
maximum or minimum is the same in any grouping; the tail window keeps every block that can
still reach the window of the end time.  The block sizes 1, 7 and 1000 split the rows at
every place, within and across the window's edge."""
import json
import math

import numpy as np
import pytest

from fltrack.studies.metrics import RunMetrics, rounded, summary
from fltrack.studies.results import Results

pytestmark = pytest.mark.unit

VEHICLE = (["time"] + [f"plant.o_world[{i}]" for i in (1, 2, 3)]
           + [f"exosystem.target_pos[{i}]" for i in (1, 2, 3)]
           + [f"exosystem.ref_pos[{i}]" for i in (1, 2, 3)]
           + ["controller.thrust"] + [f"controller.torque_body[{i}]" for i in (1, 2, 3)])


def _data(columns, n, dt=0.01, seed=1):
    rng = np.random.default_rng(seed)
    data = rng.normal(size=(n, len(columns))) * 10
    data[:, 0] = np.arange(n) * dt
    return data


def _direct_vehicle(data, columns, last):
    """The figures from the whole arrays (summary's formulas before streaming)."""
    col = {c: data[:, k] for k, c in enumerate(columns)}
    t = col["time"]
    tail = t >= t[-1] - last - 1e-9
    o = np.stack([col[f"plant.o_world[{i}]"] for i in (1, 2, 3)], axis=1)
    tg = np.stack([col[f"exosystem.target_pos[{i}]"] for i in (1, 2, 3)], axis=1)
    rf = np.stack([col[f"exosystem.ref_pos[{i}]"] for i in (1, 2, 3)], axis=1)
    ny, ne = np.linalg.norm(o - tg, axis=1), np.linalg.norm(o - rf, axis=1)
    f = col["controller.thrust"][:, None]
    tau = np.stack([col[f"controller.torque_body[{i}]"] for i in (1, 2, 3)], axis=1)
    out = {"t_end": float(t[-1]), "rows": len(t),
           f"max_norm_y_last_{last:g}s": float(ny[tail].max()), "max_norm_y": float(ny.max()),
           "final_norm_y": float(ny[-1]),
           f"max_norm_oA_minus_or_last_{last:g}s": float(ne[tail].max()),
           "final_norm_oA_minus_or": float(ne[-1]),
           "peak_thrust": float(np.abs(f).max()), "min_thrust": float(f.min()),
           "peak_torque": float(np.abs(tau).max()),
           "peak_torque_norm": float(np.linalg.norm(tau, axis=1).max())}
    return {k: (round(v, 12) if isinstance(v, float) and math.isfinite(v) else v)
            for k, v in out.items()}


def _streamed(columns, data, block, last=10.0, kind=None):
    m = RunMetrics(last=last, block=block, kind=kind)
    m.begin(columns)
    for row in data:
        m.row(list(row))
    return m


@pytest.mark.parametrize("block", [1, 7, 1000])
@pytest.mark.parametrize("n, last", [(4001, 10.0), (1234, 10.0), (300, 10.0), (777, 2.5)])
def test_vehicle_figures_stream_equal_the_whole_arrays(block, n, last):
    """A run of 40 s (4001 rows), an interrupted one (12.3 s), one shorter than the window
    (3 s: every row in it) and a 2.5 s window over 7.8 s."""
    data = _data(VEHICLE, n)
    want = _direct_vehicle(data, VEHICLE, last)
    m = _streamed(VEHICLE, data, block, last)
    assert rounded(m.figures()) == want
    assert summary(Results.of(VEHICLE, data), last=last) == want
    assert m.kind == "vehicle"


def test_the_tail_keeps_only_what_can_reach_the_window():
    """Memory: the blocks kept for the window cover at most the window plus one block,
    whatever the run's length (40 s windows of 10 s at 10 ms: 1001 rows + a block)."""
    m = RunMetrics(last=10.0, block=100)
    m.begin(VEHICLE)
    data = _data(VEHICLE, 40001)
    for row in data:
        m.row(row)
    m.figures()
    kept = sum(len(t) for t, _ in m.acc("ny").tail)
    assert 1001 <= kept <= 1001 + 2 * 100


def test_a_nan_propagates_like_ndarray_max():
    """A NaN in ||y|| (a row of a diverging run) makes the maxima NaN, as np.max does."""
    data = _data(VEHICLE, 500)
    data[123, 1] = np.nan
    want = _direct_vehicle(data, VEHICLE, 10.0)
    got = rounded(_streamed(VEHICLE, data, 7).figures())
    assert math.isnan(want["max_norm_y"]) and math.isnan(got["max_norm_y"])
    assert json.dumps(got) == json.dumps(want)      # NaN written as NaN in both


def _formation_columns(agents, d=3):
    cols = ["time"]
    for a in agents:
        cols += [f"{a}_plant.o_world[{i}]" for i in range(1, d + 1)]
        cols += [f"{a}_exosystem.target_pos[{i}]" for i in (1, 2, 3)]
        cols += [f"{a}_exosystem.vs_offset[{i}]" for i in (1, 2, 3)]
    cols += [f"{agents[0]}_exosystem.vs_R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
    return cols


def _direct_formation(data, columns, agents, d):
    """formation_metrics' and formation_summary's formulas over the whole arrays."""
    col = {c: data[:, k] for k, c in enumerate(columns)}
    t = col["time"]
    n = len(t)
    o = {a: np.stack([col[f"{a}_plant.o_world[{i}]"] for i in range(1, d + 1)], axis=1)
         for a in agents}
    b = {a: np.stack([col[f"{a}_exosystem.vs_offset[{i}]"] for i in (1, 2, 3)], axis=1)
         for a in agents}
    R = np.stack([col[f"{agents[0]}_exosystem.vs_R[{i},{j}]"] for i in (1, 2, 3)
                  for j in (1, 2, 3)], axis=1).reshape(-1, 3, 3)
    shape = np.zeros(n)
    for a in agents[1:]:
        want = np.einsum("nij,nj->ni", R, b[a] - b[agents[0]])[:, :d]
        shape = np.maximum(shape, np.linalg.norm((o[a] - o[agents[0]]) - want, axis=1))
    ys = {a: np.linalg.norm(o[a] - np.stack([col[f"{a}_exosystem.target_pos[{i}]"]
                                              for i in (1, 2, 3)], axis=1)[:, :d], axis=1)
          for a in agents}
    P = np.stack([o[a] for a in agents], axis=1)
    D = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=3)
    D[:, np.arange(len(agents)), np.arange(len(agents))] = np.inf
    dmin = D.min(axis=(1, 2))
    tail = t >= t[-1] - 10.0 - 1e-9
    return {"agents": list(agents), "max_shape_error": float(shape.max()),
            "max_shape_error_last_10s": float(shape[tail].max()),
            "max_agent_norm_y_last_10s": float(max(ys[a][tail].max() for a in agents)),
            "min_distance": float(dmin.min()),
            "min_distance_after_5s": float(dmin[t >= 5.0].min()) if (t >= 5.0).any()
            else None}


@pytest.mark.parametrize("d", [3, 2])
@pytest.mark.parametrize("block", [1, 7, 1000])
@pytest.mark.parametrize("n", [3001, 301])
def test_formation_figures_stream_equal_the_whole_arrays(d, block, n):
    """Three agents in space and in the plane, 30 s and 3 s (no row after 5 s: None)."""
    agents = ("a0", "a1", "a2")
    cols = _formation_columns(agents, d)
    data = _data(cols, n, seed=3)
    m = _streamed(cols, data, block)
    assert m.figures() == _direct_formation(data, cols, agents, d)
    assert m.kind == "formation"


def test_columns_the_figures_cannot_use_raise_as_before():
    """No component records a vehicle's commands or target: only the rows and the time
    (what summary() gave for such a system), and a formation whose agents lack targets is
    a KeyError that run.py turns into its summary_note."""
    cols = ["time", "ball.h", "ball.v"]
    m = _streamed(cols, _data(cols, 50), 7)
    assert m.figures() == {"t_end": 0.49, "rows": 50}
    cols = ["time", "a0_plant.o_world[1]", "a1_plant.o_world[1]"]
    with pytest.raises(KeyError):
        _streamed(cols, _data(cols, 20), 7).figures()
