"""Adaptive communication step: step doubling with rollback through FMU state."""
from dataclasses import replace

import numpy as np
import pytest

from fltrack.master import CoSimulation, MasterError
from fltrack.master.monolithic import monolithic_solution
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario

POS = ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]"]


def run(ex, tmp_path, name="a.csv"):
    sc = load_scenario("case_iii")
    sim = CoSimulation(sc.system, sc.parameter_sets(), [])
    result = sim.run(ex, tmp_path / name)
    assert result.completed, result.error
    return result, Results(tmp_path / name)


def test_rollback_leaves_no_trace(fmus, tmp_path):
    """With the step pinned (step_min = step = step_max = H) and every trial accepted, each
    step is one trial of H, a rollback, and two steps of H/2: the result must be the fixed
    H/2 run bit for bit, or the FMU states did not restore everything.  H = 2^-7 s, so
    that the times add up exactly in both runs."""
    H = 2.0 ** -7
    base = replace(load_scenario("case_iii").experiment, stop=2.0, output_interval=H)
    _, adaptive = run(replace(base, adaptive=True, tolerance=1e12, step=H, step_min=H,
                              step_max=H), tmp_path, "ad.csv")
    _, fixed = run(replace(base, step=H / 2), tmp_path, "fx.csv")
    assert np.array_equal(adaptive.time, fixed.time)
    assert np.array_equal(adaptive.data, fixed.data)


def test_adaptive_run_survives_a_first_step_that_diverges_when_fixed(fmus, tmp_path):
    """A fixed 100 ms step diverges in the flip (largest stable: 52 ms, docs/convergence.md);
    adaptive, starting at 100 ms, rejects and shrinks through the flip and then grows.
    Deviation from the monolithic reference: measured 0.149 m at tolerance 0.1; bound 0.2."""
    ex = replace(load_scenario("case_iii").experiment, adaptive=True, tolerance=0.1, step=0.1,
                 output_interval=0.2, step_max=0.2)
    result, r = run(ex, tmp_path)
    st = result.stats
    assert st["rejected"] + st["failed"] > 0
    steps = np.array(st["steps"])
    early = steps[steps[:, 0] < 1.5, 1]
    late = steps[steps[:, 0] > 10.0, 1]
    assert early.min() < 0.01 and late.max() > 0.08
    sc = load_scenario("case_iii")
    ref = monolithic_solution(sc.system, sc.parameter_sets(), POS, 0.0, 40.0, r.time, rtol=1e-10, atol=1e-10)
    dev = np.linalg.norm(r.vector("plant.o_world") - np.stack([ref.column(c) for c in POS], 1), axis=1)
    assert dev.max() < 0.2


def test_adaptive_needs_a_sensible_experiment(fmus, tmp_path):
    base = load_scenario("case_iii").experiment
    for bad, words in [(replace(base, adaptive=True, output_interval=None), "output interval"),
                       (replace(base, adaptive=True, tolerance=0.0), "tolerance"),
                       (replace(base, adaptive=True, step_min=0.1), "step_min")]:
        with pytest.raises(MasterError, match=words):
            run(bad, tmp_path)
