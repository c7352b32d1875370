"""The exosystem in the general case b_r != 0 (virtual structure on SE(3) x R^3) and as a
formation follower: the attitude law, exact target derivatives, references, consensus."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fltrack.contract import ParameterError
from fltrack.exosystem import references as refs
from fltrack.exosystem.core import GEN, OMEGA, ROT, ExosystemCore
from fltrack.exosystem.interface import INTERFACE, PORT_SIZE
from fltrack.geometry import exp_so3, mat_mul, orthonormality_error, transpose, vee

U0 = [0.0] * len(INTERFACE.inputs)


def params(**kw):
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update(kw)
    return p


def general(**kw):
    return ExosystemCore(params(**{"Rr_rate": 0.3, "Rr_axis[1]": 0.2, "Rr_axis[2]": 0.3,
                                   "Rr_axis[3]": 1.0, "br0[1]": 5.0, "br1[1]": 8.0, "br1[2]": 2.0,
                                   "br_t0": 1.0, "br_duration": 2.0, "bV0[1]": 5.0,
                                   "oV0_world[1]": -50.0, "kW": 1.5, "IV[1,1]": 1.0,
                                   "IV[2,2]": 2.0, "IV[3,3]": 3.0, "OmegaV0_body[1]": 0.5, **kw}))


def test_law_is_eq14_with_the_vee_map_for_a_constant_reference():
    """Constant R_r, I_V = I: T_Vd = kR R_V^T vee(E - E^T) - kW Omega_V, E = R_r R_V^T."""
    Rr = exp_so3((0.3, -0.4, 0.2))
    RV = exp_so3((-1.0, 0.5, 2.0))
    W = (0.3, -0.2, 0.5)
    core = ExosystemCore(params(kR=1.7, kW=0.8, **{f"Rr0[{i + 1},{j + 1}]": Rr[3 * i + j]
                                                  for i in range(3) for j in range(3)}))
    x = core.initial_state()
    x[ROT:ROT + 9] = RV
    x[OMEGA:OMEGA + 3] = W
    _, _, TVd, _ = core.attitude_jets(0.0, x)
    E = mat_mul(Rr, transpose(RV))
    EmET = tuple(a - b for a, b in zip(E, transpose(E)))
    v = vee(EmET)      # the axial vector of the skew matrix E - E^T
    expect = np.array([sum(RV[3 * k + i] * v[k] for k in range(3)) for i in range(3)])
    assert np.allclose(TVd[0], 1.7 * expect - 0.8 * np.array(W), atol=1e-12)


def test_attitude_tracks_a_turning_reference_from_far_away():
    """From 170 degrees off, R_V converges to R_r(t) (turning at 0.3 rad/s): almost global."""
    core = ExosystemCore(params(Rr_rate=0.3, kR=2.0, kW=2.0, **{
        f"RV0[{i + 1},{j + 1}]": v for (i, j), v in
        zip([(i, j) for i in range(3) for j in range(3)], exp_so3((0.0, math.radians(170), 0.0)))}))
    x = core.initial_state()
    for k in range(2000):
        x = core.step(0.01 * k, 0.01, x, U0)
    Rr = core.att(20.0)
    assert np.abs(np.array(x[ROT:ROT + 9]) - np.array(Rr)).max() < 1e-4
    assert orthonormality_error(x[ROT:ROT + 9]) < 1e-12


def test_target_derivatives_are_exact_along_the_trajectory():
    """target_vel ... target_snap are the derivatives of target_pos (central differences,
    away from the kinks of b_r's fifth derivative at the ends of its transition)."""
    core = general()
    dt = 1e-3
    x = core.initial_state()
    ys, ts = [], []
    for k in range(5000):
        ys.append(core.outputs(k * dt, x, U0))
        ts.append(k * dt)
        x = core.step(k * dt, dt, x, U0)
    Y, t = np.array(ys), np.array(ts)
    away = (np.abs(t[1:-1] - 1.0) > 0.01) & (np.abs(t[1:-1] - 3.0) > 0.01)
    for m in range(4):
        val, der = Y[:, 3 * m:3 * m + 3], Y[:, 3 * (m + 1):3 * (m + 2)]
        fd = (val[2:] - val[:-2]) / (2 * dt)
        scale = 1.0 + np.abs(der).max()
        assert np.abs(fd - der[1:-1])[away].max() < 2e-5 * scale, m


def test_numerical_step_matches_a_tight_reference():
    core = general()
    x0 = core.initial_state()

    def rhs(t, x):
        return core.derivatives(t, list(x), U0)

    sol = solve_ivp(rhs, (0, 2.0), x0, method="DOP853", rtol=1e-11, atol=1e-11)
    x = x0
    for k in range(200):
        x = core.step(0.01 * k, 0.01, x, U0)
    assert np.abs(np.array(x) - sol.y[:, -1]).max() < 1e-5   # b_r^(5) jumps at t = 1 s


def test_zero_offset_is_the_particle_case():
    """The same core with b = 0 and a static attitude takes the exact particle step."""
    core = ExosystemCore(params(**{"oV0_world[1]": -50.0}))
    assert core.exact and core.rot_static and core.off_static
    y = core.outputs(0.0, core.initial_state(), U0)
    assert y[0:3] == [-50.0, 0.0, 0.0]


def test_smoothstep_is_c4():
    for tau in (0.0, 1.0):
        assert refs.smoothstep9(tau)[1:] == (0.0, 0.0, 0.0, 0.0)
    d = 1e-5
    for tau in (0.2, 0.5, 0.9):
        s = refs.smoothstep9(tau)
        for k in range(4):
            fd = (refs.smoothstep9(tau + d)[k] - refs.smoothstep9(tau - d)[k]) / (2 * d)
            assert fd == pytest.approx(s[k + 1], rel=1e-6, abs=1e-6)
    # continuity of derivatives 1-4 across the ends
    for k in range(1, 5):
        assert abs(refs.smoothstep9(1e-8)[k]) < 1e-3 and abs(refs.smoothstep9(1 - 1e-8)[k]) < 1e-3


def test_generator_flow_is_exact():
    z0 = list(np.random.default_rng(4).normal(size=refs.N_GEN))
    sol = solve_ivp(lambda t, z: refs.generator_rate(z, 0.7), (0, 2.5), z0, rtol=1e-12, atol=1e-12)
    assert np.abs(np.array(refs.propagate(z0, 0.7, 2.5)) - sol.y[:, -1]).max() < 1e-9
    assert np.allclose(refs.propagate(refs.propagate(z0, 0.7, 1.3), 0.7, -1.3), z0)


@pytest.mark.parametrize("kind", [refs.CIRCLE, refs.FIGURE8, refs.HELIX, refs.HOVER])
def test_a_follower_learns_the_leaders_reference(kind):
    """Distributed observer: starting from z = 0 the follower's generator state converges to
    the leader's (here fed with the exact leader signal, held over 10 ms steps, stamped)."""
    leader = ExosystemCore(params(reference=kind, ref_rate=0.8))
    follower = ExosystemCore(params(reference=kind, ref_rate=0.8, leader=False, nbr1_weight=1.0,
                                    kappa=3.0))
    xl, xf = leader.initial_state(), follower.initial_state()
    t = 0.0
    for k in range(800):
        yl = leader.outputs(t, xl, U0)
        u = list(U0)
        u[9:9 + PORT_SIZE] = yl[18:18 + PORT_SIZE]    # coord_t, coord_*
        xf = follower.step(t, 0.01, xf, u)
        xl = leader.step(t, 0.01, xl, U0)
        t += 0.01
    zl = leader.generator_at(t, xl, U0)
    assert np.abs(np.array(xf[GEN:GEN + refs.N_GEN]) - np.array(zl)).max() < 1e-6


@pytest.mark.parametrize("over, name, words", [
    ({"br1[1]": 3.0}, "br_duration", "not differentiable"),
    ({"br_duration": -1.0}, "br_duration", ">= 0"),
    ({"Rr0[1,1]": 0.5}, "Rr0", "not a rotation"),
    ({"Rr_rate": 1.0, "Rr_axis[3]": 0.0}, "Rr_axis", "non-zero axis"),
    ({"leader": False}, "nbr1_weight", "at least one neighbour"),
    ({"nbr2_weight": 1.0}, "nbr2_weight", "listens to no neighbour"),
    ({"leader": False, "nbr1_weight": -1.0}, "nbr1_weight", ">= 0"),
    ({"leader": False, "nbr1_weight": 1.0, "reference": refs.EXTERNAL}, "reference", "external"),
    ({"kR": 0.0}, "kR", "> 0"),
])
def test_bad_general_parameters_are_named(over, name, words):
    with pytest.raises(ParameterError) as e:
        ExosystemCore(params(**over))
    assert e.value.name == name and words in str(e.value)
