"""Formations through 21 (or 12) real FMU instances: the decentralized virtual structure.

Bounds, derived (docs/formation.md):
* consensus: a follower's estimate of the leader's generator converges at the rate
  kappa * lambda_min(H) (H: the followers' Laplacian plus the leader's pinning; wheel of 7:
  5 x 1 = 5/s; path of 4: 5 x 0.198 = 0.99/s), faster than the virtual structure's own
  slowest mode, s^2 + kv s + kp (real part -0.25).  So once the estimates have converged the
  copies' disagreement, hence the shape error, decays at least like e^(-0.25 t): from its
  value at 10 s, shape(t) <= 2 shape(10) e^(-0.25 (t - 10)) (2: margin for the oscillating
  envelope); over the last 10 s it is below 1 cm (wheel) and 3 cm (path of 4).
* with the exact plan as every follower's first estimate the copies never disagree: the
  shape error stays at integration level (measured 5e-6 m); <= 1e-4 m.
* identical vehicles flying a non-rotating formation share their tracking error (common
  mode), so even under mismatch (5.5 m per vehicle) the shape holds.
* safety: the closest pair of vehicles stays above 5 m (half the 10 m spacing) after 5 s.
"""
import re
from pathlib import Path

import numpy as np
import pytest

from fltrack.ssp.formation import FormationError, make_formation, write_formation
from fltrack.studies.plots import formation_metrics
from fltrack.testing import FORMATION_SAFETY, check_consensus_decay

SAFETY = FORMATION_SAFETY
ROOT = Path(__file__).resolve().parent.parent


def metrics(run_case, scenario, **kw):
    result, r = run_case(scenario, h=0.01, **kw)
    m = formation_metrics(r)
    return r.time, m


def test_formation_from_a_late_clock_converges_and_keeps_its_distance(run_case):
    t, m = metrics(run_case, "formation_late_nominal")
    assert m["shape"].max() > 1.0            # the followers really had to catch up
    check_consensus_decay(t, m["shape"], 0.01)      # measured 3.7e-3 m over [30, 40] s
    assert m["min_distance"][t >= 5.0].min() > SAFETY
    # the centre agent tracks the circle: its own y sits on the O(h) floor
    lead = m["agents"][0]
    assert m["y"][lead][t >= 30.0].max() <= 1.2 * 0.105 * 0.01
    # docs/formation.md's row says the same: min distance over the whole run and after 5 s,
    # to its printed digits (0.01 m: half the last digit, plus this test recording every
    # step where the table's run records every 5th)
    row = next(line for line in (ROOT / "docs" / "formation.md").read_text().splitlines()
               if line.startswith("| formation_late_nominal"))
    whole, after5 = (float(x) for x in re.findall(r"([\d.]+) m / ([\d.]+) m \|$", row)[0])
    assert abs(m["min_distance"].min() - whole) <= 0.01, (m["min_distance"].min(), whole)
    assert abs(m["min_distance"][t >= 5.0].min() - after5) <= 0.01


@pytest.mark.parametrize("case, y_max", [("nominal", 1.3e-3), ("disturbed", 0.08), ("mismatch", 6.0)])
def test_formation_holds_its_shape(run_case, case, y_max):
    t, m = metrics(run_case, f"formation_{case}")
    assert m["shape"].max() <= 1e-4
    assert max(m["y"][a][t >= 30.0].max() for a in m["agents"]) <= y_max
    assert m["min_distance"].min() > SAFETY


def test_centre_agent_tracks_the_circle(run_case):
    result, r = run_case("formation_nominal", h=0.01)
    o = r.vector("a0_plant.o_world")
    ref = r.vector("a0_exosystem.ref_pos")
    e = np.linalg.norm(o - ref, axis=1)
    # like the single vehicle of case (i): 7.5e-3 m at 40 s, shrinking like e^(-0.25 t)
    assert e[-1] < 0.01 and e[-1] < e[np.argmin(np.abs(r.time - 20.0))] * np.exp(-0.25 * 20) * 3


def test_four_vehicles_on_a_line_graph_converge(run_case, tmp_path, fmus):
    f = make_formation(4, 10.0, "line", phase_error=0.5)
    write_formation(tmp_path / "line", f, fmu_dir=str(fmus["plant"].parent),
                    scenario_dir=tmp_path, prefix="line", cases=("nominal",))
    t, m = metrics(run_case, str(tmp_path / "line_nominal.toml"))
    assert len(m["agents"]) == 4
    check_consensus_decay(t, m["shape"], 0.03)      # measured 0.018 m: three hops, 3 m at 10 s
    assert m["min_distance"][t >= 5.0].min() > SAFETY


def test_a_graph_without_a_path_to_the_leader_is_refused():
    with pytest.raises(FormationError, match="no path from the leader 'a0' to a1, a2, a3"):
        make_formation(4, edges="a1-a2,a2-a3")


def test_duplicate_agent_names_are_refused():
    with pytest.raises(FormationError, match="duplicate agent name 'b'"):
        make_formation(3, names=["a", "b", "b"])


def test_a_jump_in_b_r_is_refused_before_stepping(run_case):
    result, r = run_case("general", overrides={"exosystem.br_duration": 0.0}, check=False)
    assert not result.completed and result.steps == 0
    assert "parameter 'br_duration'" in str(result.error)
    assert "not differentiable" in str(result.error)
