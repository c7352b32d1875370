"""Algebraic loops are solved, not refused: two FMUs whose outputs feed through from their
inputs, connected in a ring, and the co-simulation master's iteration at every
communication point (fixed point, Newton with a finite-difference Jacobian, auto).

The fixture (system_tests/fixtures/gain/, FMI 2.0 CS, hand-written C) is
y = k u + a sin(u) + c0 + c1 t.  With g1 (k1, a1, c0, c1) and g2 (k2, a2, c0') connected
y1 -> u2 and y2 -> u1, the loop equations are y1 = f1(y2, t), y2 = f2(y1): a scalar equation
y1 = f1(f2(y1), t) whose left minus right side has derivative 1 - f1' f2' >= 1 - 0.81 > 0
for the gains below (|f1'| <= 0.9, |f2'| <= 0.9): one root, found here by brentq to 1e-14.
The fixed-point map has gain |f1' f2'| <= 0.81 < 1, so fixed-point iteration converges too,
more slowly than Newton.
"""
import math
from pathlib import Path

import pytest
from scipy.optimize import brentq

from fltrack.master import CoSimulation, Experiment, MasterError
from fltrack.master.exchange import LoopOptions
from fltrack.ssp import ComponentDef, Connection, Parameter, SystemDef
from fltrack.studies.results import Results
from fltrack.testing import build_fixture

FIXTURES = Path(__file__).parent / "fixtures"
G1 = {"k": 0.5, "a": 0.4, "c0": 1.0, "c1": 0.5}
G2 = {"k": -0.6, "a": 0.3, "c0": -0.2, "c1": 0.0}


@pytest.fixture(scope="module")
def gain(tmp_path_factory):
    return build_fixture(FIXTURES / "gain", tmp_path_factory.mktemp("gain"))


def ring(gain):
    return SystemDef("ring", [ComponentDef("g1", str(gain), gain), ComponentDef("g2", str(gain), gain)],
                     [Connection("g1", "y", "g2", "u"), Connection("g2", "y", "g1", "u")])


def params(g1=G1, g2=G2):
    return [{f"{c}.{k}": Parameter("Real", float(v), origin="test")
             for c, g in (("g1", g1), ("g2", g2)) for k, v in g.items()}]


def f(g, u, t=0.0):
    return g["k"] * u + g["a"] * math.sin(u) + g["c0"] + g["c1"] * t


def solution(t, g1=G1, g2=G2):
    y1 = brentq(lambda y: y - f(g1, f(g2, y), t), -100.0, 100.0, xtol=1e-14, rtol=1e-15)
    return y1, f(g2, y1)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("method", ["auto", "newton", "fixed-point"])
def test_a_loop_of_two_feedthrough_fmus_is_solved_at_every_communication_point(
        gain, tmp_path, method, algorithm):
    sim = CoSimulation(ring(gain), params(), ["g1.y", "g2.y", "g1.u", "g2.u"],
                       loop_options=LoopOptions(method=method, tolerance=1e-12))
    assert sim.coupling.loops == [["g1", "g2"]]
    result = sim.run(Experiment(0.0, 2.0, 0.1, algorithm=algorithm), tmp_path / "r.csv")
    assert result.completed, result.error
    r = Results(tmp_path / "r.csv")
    assert len(r.time) == 21
    for k, t in enumerate(r.time):
        y1, y2 = solution(t)
        assert abs(r["g1.y"][k] - y1) <= 1e-10 and abs(r["g2.y"][k] - y2) <= 1e-10, t
        assert abs(r["g2.u"][k] - r["g1.y"][k]) <= 1e-10 and abs(r["g1.u"][k] - r["g2.y"][k]) <= 1e-10
    stats = result.stats["algebraic_loops"]
    assert stats["loops"] == [["g1", "g2"]] and stats["method"] == method
    assert stats["solves"] == 2 + 20       # initialization (twice), then every point
    assert stats["max_residual"] <= 1e-12 * (1 + 3.0)
    if method == "fixed-point":
        assert stats["jacobians"] == 0 and stats["max_iterations"] > 10
    else:
        assert stats["jacobians"] >= 1 and stats["max_iterations"] <= 6


def test_fixed_point_iteration_counts_exceed_newtons(gain, tmp_path):
    """The same loop: Newton (Jacobian kept while it converges) needs fewer iterations than
    the fixed-point map of gain up to 0.81 (measured over 2 s at h = 0.1 s: 85 Newton
    iterations, 151 evaluations of the loop, against 1012 and 1034)."""
    its = {}
    for method in ("fixed-point", "newton"):
        sim = CoSimulation(ring(gain), params(), loop_options=LoopOptions(method=method,
                                                                         tolerance=1e-12))
        result = sim.run(Experiment(0.0, 2.0, 0.1), tmp_path / f"{method}.csv")
        its[method] = result.stats["algebraic_loops"]["iterations"]
    assert its["newton"] < its["fixed-point"] / 3


def test_a_divergent_fixed_point_map_is_reported_and_newton_solves_it(gain, tmp_path):
    """k1 = 2, k2 = -0.9 (a = 0): the fixed-point map has gain -1.8, it diverges; the loop is
    linear, y1 = (c0 + c1 t + k1 c0') / (1 - k1 k2), and auto (turning to Newton) meets it to
    the default tolerance 1e-10 (1 + |y1|) (measured: 2.5e-11; the finite-difference Jacobian
    is exact only to ~1e-8, so the last Newton step leaves that much)."""
    g1, g2 = {**G1, "k": 2.0, "a": 0.0}, {**G2, "k": -0.9, "a": 0.0}
    sim = CoSimulation(ring(gain), params(g1, g2),
                       loop_options=LoopOptions(method="fixed-point", max_iterations=30))
    result = sim.run(Experiment(0.0, 1.0, 0.1), tmp_path / "fp.csv")
    assert not result.completed and result.steps == 0 and result.rows == 0
    msg = str(result.error)
    assert msg.startswith("algebraic loop {g1, g2} did not converge at t = 0 s: fixed-point "
                          "iteration, 30 iterations at most, largest residual "), msg
    assert "(tolerance 1e-10)" in msg
    sim = CoSimulation(ring(gain), params(g1, g2), ["g1.y"])
    result = sim.run(Experiment(0.0, 1.0, 0.1), tmp_path / "auto.csv")
    assert result.completed
    r = Results(tmp_path / "auto.csv")
    want = [(g1["c0"] + g1["c1"] * t + g1["k"] * g2["c0"]) / (1 - g1["k"] * g2["k"])
            for t in r.time]
    assert max(abs(a - b) for a, b in zip(r["g1.y"], want)) <= 1e-10 * (1 + max(map(abs, want)))


def test_the_loop_options_are_checked(gain):
    with pytest.raises(MasterError, match="unknown method 'secant'"):
        CoSimulation(ring(gain), params(), loop_options=LoopOptions(method="secant"))
    with pytest.raises(MasterError, match="tolerance must be > 0"):
        CoSimulation(ring(gain), params(), loop_options=LoopOptions(tolerance=0.0))


def test_measured_feedthrough_is_reported_against_the_declared(gain, tmp_path):
    """The fixture declares y <- u and it is so: measured equals declared."""
    sim = CoSimulation(ring(gain), params(), measure_feedthrough=True)
    result = sim.run(Experiment(0.0, 0.2, 0.1), tmp_path / "r.csv")
    assert result.completed
    ft = result.stats["feedthrough"]
    assert ft["used"] == "declared"
    assert ft["measured"] == [
        "g1: declared 1 dependencies of connected outputs on connected inputs (from the model "
        "description), measured 1",
        "g2: declared 1 dependencies of connected outputs on connected inputs (from the model "
        "description), measured 1"]
