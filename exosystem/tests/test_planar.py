"""The planar exosystem (dimension = 2, SE(2) x R^2): the same core, every parameter of the
motion checked planar, and the motion exactly planar (z components exactly 0, R_V a
rotation about e3) in the particle case and the general case."""
import math
import re

import pytest

from fltrack.contract import ParameterError
from fltrack.exosystem import references as refs
from fltrack.exosystem.core import ROT, ExosystemCore
from fltrack.exosystem.interface import INTERFACE

U0 = [0.0] * len(INTERFACE.inputs)
OUT = {n: k for k, n in enumerate(INTERFACE.outputs)}
Z_OUTPUTS = [f"{g}[3]" for g in ("target_pos", "target_vel", "target_acc", "target_jerk",
                                  "target_snap", "ref_pos", "vs_pos", "vs_offset")]
OFF_PLANE = [f"vs_R[{i},{j}]" for i, j in ((1, 3), (2, 3), (3, 1), (3, 2))]


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update({"dimension": 2, "reference": refs.FIGURE8, "ref_radius": 20.0, "ref_rate": 0.5})
    p.update(kw)
    return p


def turn(theta):
    c, s = math.cos(theta), math.sin(theta)
    return {"RV0[1,1]": c, "RV0[1,2]": -s, "RV0[2,1]": s, "RV0[2,2]": c}


#: the general case: a turning structure (0.3 rad/s about e3) from 1 rad off, with angular
#: velocity and a non-isotropic (but e3-principal) I_V, and a moving offset
GENERAL = {"Rr_rate": 0.3, "br0[1]": 5.0, "br1[1]": 8.0, "br1[2]": 3.0, "br_t0": 1.0,
           "br_duration": 3.0, "bV0[1]": 5.0, "bV0_rate[2]": 0.4, "oV0_world[1]": -10.0,
           "VV0_world[2]": 1.0, "IV[1,1]": 1.0, "IV[2,2]": 2.0, "IV[3,3]": 3.0, "IV[1,2]": 0.3,
           "OmegaV0_body[3]": 0.5, "TV0_body[3]": -0.2, **turn(1.0)}


def run(core, seconds=12.0, h=0.01, u=U0):
    x = core.initial_state()
    rows = [core.outputs(0.0, x, u)]
    for k in range(round(seconds / h)):
        x = core.step(k * h, h, x, u)
        rows.append(core.outputs((k + 1) * h, x, u))
    return x, rows


def assert_planar(rows):
    for k, y in enumerate(rows):
        for n in Z_OUTPUTS + OFF_PLANE:
            assert y[OUT[n]] == 0.0, (k, n, y[OUT[n]])
        assert y[OUT["vs_R[3,3]"]] == 1.0, (k, y[OUT["vs_R[3,3]"]])


@pytest.mark.parametrize("kind", [refs.FIGURE8, refs.HELIX, refs.HOVER])
def test_particle_case_stays_exactly_planar(kind):
    core = ExosystemCore(params(reference=kind, ref_climb_rate=0.0, **{"oV0_world[2]": 5.0}))
    assert core.exact is True          # the particle case: the exact step
    _, rows = run(core)
    assert_planar(rows)
    # and it moves in the plane (this is not a run that stands still)
    assert max(abs(y[OUT["target_pos[2]"]]) for y in rows) > 1.0


def test_general_case_stays_exactly_planar_and_tracks():
    # kR = kW = 2: the attitude error obeys e_W' = -2 kR e_R - kW e_W (poles -1 +- i sqrt 3),
    # behind the filter (26) (k1 = k2 = 10): from 1 rad, e^-30 after 30 s -- far below 1e-6
    core = ExosystemCore(params(kR=2.0, kW=2.0, **GENERAL))
    assert core.exact is False and core.rot_static is False and core.off_static is False
    x, rows = run(core, 30.0)
    assert_planar(rows)
    # R_V converged to the turning R_r(t) about e3, b_V to b1
    Rr = core.att(30.0)
    assert max(abs(a - b) for a, b in zip(x[ROT:ROT + 9], Rr)) < 1e-6
    y = rows[-1]
    assert abs(y[OUT["vs_offset[1]"]] - 8.0) < 1e-3 and abs(y[OUT["vs_offset[2]"]] - 3.0) < 1e-3


def test_the_planar_run_is_the_spatial_run_on_planar_data():
    """dimension changes checks only, not the equations: the same planar data in 3D gives
    the same numbers, bit for bit."""
    kw = {k: v for k, v in GENERAL.items()}
    _, rows2 = run(ExosystemCore(params(**kw)), 3.0)
    _, rows3 = run(ExosystemCore(params(dimension=3, **kw)), 3.0)
    assert rows2 == rows3


def test_an_external_reference_in_2d_reads_no_z_inputs():
    u = list(U0)
    for q in ("pos", "vel", "acc"):
        u[INTERFACE.inputs.index(f"ref_{q}_in[1]")] = 1.0
        u[INTERFACE.inputs.index(f"ref_{q}_in[3]")] = 7.0
    _, rows = run(ExosystemCore(params(reference=refs.EXTERNAL)), 1.0, u=u)
    assert_planar(rows)
    assert rows[-1][OUT["target_pos[1]"]] != 0.0
    _, rows3 = run(ExosystemCore(params(reference=refs.EXTERNAL, dimension=3)), 1.0, u=u)
    assert rows3[-1][OUT["target_pos[3]"]] != 0.0    # in 3D they are read


@pytest.mark.parametrize("kw, name", [
    ({"dimension": 4}, "dimension"),
    ({"reference": refs.CIRCLE}, "reference"),
    ({"reference": refs.HELIX}, "ref_climb_rate"),          # its default climbs at 1 m/s
    ({"ref_center[3]": 1.0}, "ref_center[3]"),
    ({"br1[3]": 1.0, "br_duration": 1.0}, "br1[3]"),
    ({"oV0_world[3]": -50.0}, "oV0_world[3]"),
    ({"gen0_x1[3]": 2.0, "leader": False, "nbr1_weight": 1.0}, "gen0_x1[3]"),
    ({"OmegaV0_body[1]": 0.1}, "OmegaV0_body[1]"),
    ({"TV0_rate_body[2]": 0.1}, "TV0_rate_body[2]"),
    ({"Rr_rate": 0.2, "Rr_axis[1]": 1.0}, "Rr_axis[1]"),
    ({"RV0[2,2]": 0.0, "RV0[2,3]": -1.0, "RV0[3,2]": 1.0, "RV0[3,3]": 0.0}, "RV0[2,3]"),
    ({"Rr0[1,1]": -1.0, "Rr0[3,3]": -1.0}, "Rr0[3,3]"),     # a flip about e2: not about e3
    ({"IV[1,3]": 0.1}, "IV[1,3]"),
])
def test_non_planar_parameters_are_named(kw, name):
    with pytest.raises(ParameterError, match=re.escape(f"parameter '{name}'")) as e:
        ExosystemCore(params(**kw))
    assert "planar" in str(e.value) or name == "dimension", str(e.value)


def test_the_same_parameters_are_fine_in_3d():
    ExosystemCore(params(dimension=3, reference=refs.CIRCLE, **{"oV0_world[3]": -50.0,
                                                                 "OmegaV0_body[1]": 0.1}))
