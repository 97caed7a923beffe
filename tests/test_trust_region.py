"""The fractal solver's two compiled linear-algebra kernels on their own: the block-wise
eigen-decomposition and the trust-region subproblem step
(:mod:`handopt.families.fractal.kernels.trust_region`). The compiled and the Python
Newton both call them, so comparing the two solvers cannot catch an error in them."""
import numpy as np
import pytest

from handopt.families.fractal.kernels.trust_region import symmetric_eigh, trust_region_step


def _block_matrix(rng, sizes, m):
    """A symmetric (m, m) matrix whose non-zero off-diagonal entries form blocks of the
    given sizes on a random permutation of the variables (the rest 1 × 1)."""
    A = np.diag(rng.uniform(0.5, 3.0, m))
    perm = rng.permutation(m)
    at = 0
    for k in sizes:
        idx = perm[at:at + k]
        at += k
        B = rng.standard_normal((k, k))
        A[np.ix_(idx, idx)] = B + B.T
    return A


@pytest.mark.parametrize("seed", range(6))
def test_block_eigh_is_an_eigendecomposition_in_ascending_order(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(6, 34))
    sizes = [int(rng.integers(2, 6)) for _ in range(int(rng.integers(0, 4)))]
    sizes = [k for k, tot in zip(sizes, np.cumsum(sizes)) if tot <= m]
    A = _block_matrix(rng, sizes, m)
    w, V = symmetric_eigh(A)
    assert np.all(np.diff(w) >= 0)
    np.testing.assert_allclose(w, np.linalg.eigvalsh(A), rtol=0, atol=1e-12 * np.abs(w).max())
    np.testing.assert_allclose(V.T @ V, np.eye(m), atol=1e-12)
    np.testing.assert_allclose(A @ V, V * w, atol=1e-11 * np.abs(w).max())
    # a variable outside every block is its own eigenvector (exactly)
    lone = [i for i in range(m) if np.count_nonzero(A[i]) == 1]
    for i in lone:
        col = np.flatnonzero(V[i] != 0)
        assert len(col) == 1 and V[i, col[0]] == 1.0 and w[col[0]] == A[i, i]


def _model(w, c, s):
    return float(c @ s + 0.5 * s @ (w * s))


@pytest.mark.parametrize("seed", range(8))
def test_trust_region_step_solves_the_subproblem(seed):
    """The step minimises cᵀs + ½ sᵀ diag(w) s over |s| ≤ Δ: the KKT conditions
    (s = −c/(w + λ), λ ≥ max(0, −w_min), λ·(Δ − |s|) = 0), and no random point of the
    ball does better."""
    rng = np.random.default_rng(100 + seed)
    m = int(rng.integers(2, 12))
    w = np.sort(rng.uniform(-2.0, 5.0, m) if seed % 2 else rng.uniform(0.1, 5.0, m))
    c = rng.standard_normal(m)
    delta = float(rng.uniform(0.05, 2.0))
    s = trust_region_step(w, c, delta)
    ns = float(np.linalg.norm(s))
    assert ns <= delta * (1 + 1e-9)
    if w[0] > 0 and np.linalg.norm(c / w) <= delta:
        np.testing.assert_allclose(s, -c / w, rtol=1e-14)  # the Newton step, inside
    else:
        assert ns == pytest.approx(delta, rel=1e-8)  # on the boundary
        lam = -(c + w * s) / s  # s_i (w_i + λ) = −c_i, one λ for every i
        assert lam.max() - lam.min() <= 1e-6 * max(1.0, abs(lam).max())
        assert lam.mean() >= max(0.0, -w[0]) - 1e-9
    best = _model(w, c, s)
    for _ in range(2000):
        u = rng.standard_normal(m)
        u *= delta * rng.uniform(0, 1) ** (1 / m) / np.linalg.norm(u)
        assert _model(w, c, u) >= best - 1e-9 * max(1.0, abs(best))


def test_trust_region_step_follows_negative_curvature_in_the_hard_case():
    """With the gradient orthogonal to the most negative mode (c₀ = 0, w₀ < 0) the step
    still goes to the boundary, along that mode: a symmetric start leaves the saddle."""
    w = np.array([-1.0, 2.0, 3.0])
    c = np.array([0.0, 0.1, -0.2])
    delta = 0.5
    s = trust_region_step(w, c, delta)
    assert np.linalg.norm(s) == pytest.approx(delta, rel=1e-9)
    assert abs(s[0]) > 0.4  # most of the step along the negative mode
    assert _model(w, c, s) < 0.0  # better than not moving
