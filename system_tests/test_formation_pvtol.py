"""A formation of a non-quadrotor class: five PVTOLs (scenarios/formation_pvtol_*, generated
by ``fltrack formation --vehicle pvtol --n 5 --phase-error 0.5``), 15 FMU instances, every
follower starting from the leader's plan half a radian late.

Bounds, derived as for the quadrotor's formations (system_tests/test_formation.py,
docs/formation.md): the consensus of the followers' estimates runs at kappa lambda_min(H)
(wheel of 5: 5 x 1 = 5/s), faster than the virtual structure's slowest mode (real part
-0.25), so the shape error decays at least like e^(-0.25 t) from its value at 10 s (factor
2 of margin for the oscillating envelope) and is below 1 cm over the last 10 s (measured
2.7e-3 m).  The exosystem is the planar one (dimension = 2), the same for every class, so
this part of the bound does not depend on the vehicle.  Once the copies agree every agent
flies the same motion shifted by its offset: its tracking error ||y_i|| is the single
PVTOL's (pvtol_nominal) up to the residual disagreement, within 20 % over the last 10 s
(measured 2.69935e-5 m against 2.69925e-5 m).  Safety: the closest pair stays above 5 m,
half the 10 m spacing, over the whole run (measured 7.12 m; 8.81 m after 5 s).
"""
import numpy as np

from fltrack.studies.plots import formation_metrics
from fltrack.testing import FORMATION_SAFETY as SAFETY, check_consensus_decay


def test_a_formation_of_pvtols_converges_and_keeps_its_distance(run_scenario):
    _, r = run_scenario("formation_pvtol_nominal")
    m = formation_metrics(r)
    t = r.time
    assert len(m["agents"]) == 5 and m["positions"].shape[2] == 2      # planar vehicles
    assert m["shape"].max() > 1.0               # the followers really had to catch up
    check_consensus_decay(t, m["shape"], 0.01)
    assert m["min_distance"].min() > SAFETY
    _, single = run_scenario("pvtol_nominal")
    tail = single.time >= 30.0
    y_single = np.linalg.norm(single.vector("controller.y"), axis=1)[tail].max()
    for a in m["agents"]:
        assert m["y"][a][t >= 30.0].max() <= 1.2 * y_single, a
