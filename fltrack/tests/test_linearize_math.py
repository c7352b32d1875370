"""The geometry and the spectrum bookkeeping of fltrack linearize (fltrack/studies/linearize.py):
the tangent-space reduction of a rotation is the exponential chart's Jacobian, and the
block-triangular split keeps the spectrum."""
import numpy as np
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from fltrack.studies.linearize import pole_bound, rotation_groups, spectrum_blocks, tangent_maps


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


NAMES = [f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)] + [f"W[{k}]" for k in (1, 2, 3)]


def rigid_body(X):
    """R' = R W^, W' = -K vee(skew(R)) - D W (an attitude loop; 12 embedded states)."""
    R, W = X[:9].reshape(3, 3), X[9:]
    S = 0.5 * (R - R.T)
    K, D = np.diag([2.0, 3.0, 4.0]), np.diag([1.0, 0.5, 2.0])
    return np.concatenate([(R @ hat(W)).ravel(), -K @ np.array([S[2, 1], S[0, 2], S[1, 0]])
                           - D @ W + np.cross(W, [0.1, 0.2, 0.3])])


def test_tangent_reduction_is_the_exponential_charts_jacobian():
    """A = P J E equals the Jacobian of xi' = G(xi, W) in the chart R = R0 exp(xi^) at xi = 0
    (computed by differences of the chart's own vector field), at a moving point (W != 0)."""
    R0 = expm(hat([0.3, -1.1, 0.7]))
    W0 = np.array([0.4, -0.8, 1.3])
    X = np.concatenate([R0.ravel(), W0])
    groups = rotation_groups(NAMES, X)
    assert groups == [(0, "R")]
    E, P, tnames = tangent_maps(NAMES, X, groups)
    assert tnames[:3] == ["R.xi[1]", "R.xi[2]", "R.xi[3]"] and tnames[3:] == NAMES[9:]
    assert np.allclose(P @ E, np.eye(6), atol=1e-15)
    h = 1e-6
    J = np.zeros((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        J[:, j] = (rigid_body(X + e) - rigid_body(X - e)) / (2 * h)
    A = P @ J @ E

    def chart(q):
        """q' in the chart: R = R0 exp(q^) -> xi' = dexp_{-xi}^-1 (W), W' as is."""
        xi, W = q[:3], q[3:]
        R = R0 @ expm(hat(xi))
        d = rigid_body(np.concatenate([R.ravel(), W]))
        # xi' solves R0 d/dt exp(xi^) = R W^: by differences of log along the flow
        dt = 1e-4
        xin = Rotation.from_matrix(R0.T @ R @ expm(hat(W) * dt)).as_rotvec()
        xim = Rotation.from_matrix(R0.T @ R @ expm(-hat(W) * dt)).as_rotvec()
        return np.concatenate([(xin - xim) / (2 * dt), d[9:]])

    q0 = np.concatenate([np.zeros(3), W0])
    Ac = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-5
        Ac[:, j] = (chart(q0 + e) - chart(q0 - e)) / 2e-5
    assert np.abs(A - Ac).max() < 1e-5, (A, Ac)
    # the rotation block has the transport term -W^/2, so it is not just dxi/dW = I
    assert np.abs(A[:3, :3] + 0.5 * hat(W0)).max() < 1e-6


def test_not_a_rotation_is_not_reduced():
    X = np.concatenate([np.diag([1.0, 1.0, 1.01]).ravel(), np.zeros(3)])
    assert rotation_groups(NAMES, X) == []
    X = np.concatenate([np.diag([1.0, 1.0, -1.0]).ravel(), np.zeros(3)])   # det -1
    assert rotation_groups(NAMES, X) == []


def test_blocks_keep_the_spectrum_and_mark_the_exogenous_part():
    """An exogenous oscillator (component e) drives a loop (component l): the spectrum of
    the blocks is the spectrum of A, and e's block is exogenous."""
    rng = np.random.default_rng(3)
    A = np.zeros((5, 5))
    A[0:2, 0:2] = [[0.0, -2.0], [2.0, 0.0]]              # e: +-2j
    A[2:5, 2:5] = rng.normal(size=(3, 3))                # l
    A[2:5, 0:2] = rng.normal(size=(3, 2))                # e drives l
    owner = ["e", "e", "l", "l", "l"]
    blocks = spectrum_blocks(A, [f"s{i}" for i in range(5)], owner)
    assert blocks[0]["exogenous"] and blocks[0]["components"] == ["e"]
    assert not blocks[-1]["exogenous"]
    ev = np.sort_complex(np.concatenate([b["eigenvalues"] for b in blocks]))
    assert np.allclose(ev, np.sort_complex(np.linalg.eigvals(A)), atol=1e-12)


def test_pole_bound_is_the_fifth_root_perturbation():
    """Roots of (s + p)^5 + 31 eps p^5 (the worst coefficient perturbation of size eps) lie at
    exactly p (31 eps)^(1/5) from -p: the bound is attained, and it scales as eps^(1/5)."""
    p = 5.0
    for eps in (1e-13, 1e-9):
        a = np.array([1, 5 * p, 10 * p ** 2, 10 * p ** 3, 5 * p ** 4, p ** 5], float)
        a[-1] += 31 * eps * p ** 5
        r = np.roots(a)
        assert np.allclose(np.abs(r + p), pole_bound(p, eps), rtol=1e-2)
    assert abs(pole_bound(p, 1e-9) / pole_bound(p, 1e-14) - 10.0) < 1e-9
