"""FMU-level tests of the unicycle plant: FMI 2 CS and FMI 3 ME + CS runs, named errors."""
import math

import pytest
from fmpy import simulate_fmu

from fltrack.testing import FmuRunner, refused_initialization

DISCARD = 2
V, W, TH0, T = 1.3, 0.9, 0.4, 4.0
START = {"v0": V, "Omega0": W, "theta0": TH0}


def exact_circle(t):
    return (V / W * (math.sin(TH0 + W * t) - math.sin(TH0)),
            V / W * (math.cos(TH0) - math.cos(TH0 + W * t)))


@pytest.mark.parametrize("fmi, kind", [("2", "CoSimulation"), ("3", "CoSimulation"),
                                       ("3", "ModelExchange")])
def test_unforced_run_is_the_exact_circle(fmus, fmus3, fmi, kind):
    """Through fmpy: with F = tau = 0 the robot runs on the circle of radius v / Omega (the
    ME run integrates with fmpy's CVode, relative tolerance 1e-8)."""
    fmu = (fmus if fmi == "2" else fmus3)["unicycle_plant"]
    res = simulate_fmu(fmu, fmi_type=kind, start_values=START, stop_time=T, step_size=0.01,
                       output_interval=0.5, relative_tolerance=1e-8,
                       output=["o_world[1]", "o_world[2]", "theta", "v_forward", "Omega",
                               "constraint_force", "v_world[1]", "R[2,1]"])
    tol = 1e-7 if kind == "CoSimulation" else 1e-5
    for row in res:
        ex = exact_circle(row["time"])
        assert row["o_world[1]"] == pytest.approx(ex[0], abs=tol)
        assert row["o_world[2]"] == pytest.approx(ex[1], abs=tol)
        assert row["constraint_force"] == pytest.approx(V * W, rel=1e-6)  # M = 1: M v Omega
        th = row["theta"]
        assert row["v_world[1]"] == pytest.approx(V * math.cos(th), abs=1e-12)
        assert row["R[2,1]"] == pytest.approx(math.sin(th), abs=1e-12)
    assert res[-1]["theta"] == pytest.approx(TH0 + W * T, rel=1e-6)


@pytest.mark.parametrize("values, words", [
    ({"M": -1.0}, ["parameter 'M'", "mass must be > 0"]),
    ({"b_v": -0.5}, ["parameter 'b_v'", "must be >= 0"]),
    ({"v_roll": 0.0}, ["parameter 'v_roll'", "must be > 0"]),
])
def test_bad_parameters_are_named_and_the_fmu_refuses_to_step(fmus, values, words):
    msgs, status, _ = refused_initialization(fmus["unicycle_plant"], values, "bad_param")
    assert all(w in msgs for w in words) and "fltrack_unicycle_plant" in msgs, msgs
    assert status == DISCARD


def test_nan_input_is_named(fmus):
    r = FmuRunner(fmus["unicycle_plant"], "nan_input")
    assert r.init() == [0, 0, 0]
    assert r.set_many({"force": math.nan}) == [0]
    assert any("input 'force' = nan is not finite" in m for _, m in r.messages("error"))
    assert r.step(0.01) == DISCARD
    r.free()
