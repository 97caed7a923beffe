"""Disc contacts at every local minimum of the boundary distance
(:mod:`handopt.families.fractal.contacts`),
and the fractal grasp in concave corners, where one contact per tip left the potential
kinked and the solver short of convergence."""
import math

import numpy as np
import pytest

from handopt.families.fractal.contacts import concave_polygon, object_contacts
from handopt.families.fractal.design import FractalSpec, grasp_map, hand_jacobian, tip_contacts
from handopt.families.fractal.distance import object_sdf2
from handopt.families.fractal.evaluate import grasp_test_poses
from handopt.families.fractal.grasp import potential, solve_grasp
from handopt.objects import builtin

RHO = 0.005


def _turn(V):
    """z of (incoming edge × outgoing edge) at each vertex: < 0 at a reflex vertex (CCW)."""
    a, b = V - np.roll(V, 1, axis=0), np.roll(V, -1, axis=0) - V
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _boundary_minima(V, p, cutoff, per_edge=4000):
    """Local minima of the distance from p to the closed polygon V, by dense sampling."""
    pts = []
    for j in range(len(V)):
        a, b = V[j], V[(j + 1) % len(V)]
        t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
        pts.append(a + t * (b - a))
    B = np.concatenate(pts)
    d = np.hypot(*(B - p).T)
    lo = (d < np.roll(d, 1)) & (d <= np.roll(d, -1)) & (d < cutoff)
    return np.sort(d[lo])


@pytest.mark.parametrize("obj", [f"T{i}" for i in range(1, 9)])
def test_convex_objects_have_the_sdf_contact_exactly(obj):
    shape = builtin(obj)
    assert concave_polygon(shape) is None
    p = np.random.default_rng(1).normal(size=(300, 2)) * 0.04
    tip, s, g, S = object_contacts(shape, p, RHO)
    s0, g0, S0 = object_sdf2(shape, p)
    assert np.array_equal(tip, np.arange(300))
    assert np.array_equal(s, s0) and np.array_equal(g, g0) and np.array_equal(S, S0)


@pytest.mark.parametrize("obj", ["T9", "T10"])
def test_concave_contacts_are_the_local_minima_of_the_boundary_distance(obj):
    shape = builtin(obj)
    V = concave_polygon(shape)
    assert V is not None
    rng = np.random.default_rng(2)
    # points just outside the boundary, where tips touch, and a few further out
    B = np.concatenate([V[j] + np.linspace(0, 1, 40)[:, None] * (V[(j + 1) % len(V)] - V[j])
                        for j in range(len(V))])
    reflex = V[_turn(V) < 0]
    near = (reflex[:, None, :] + rng.uniform(-RHO, RHO, size=(len(reflex), 60, 2))).reshape(-1, 2)
    p = np.concatenate([B + rng.normal(size=B.shape) * 0.004, near])
    p = p[shape.sdf(p) > 1e-4]
    tip, s, g, S = object_contacts(shape, p, RHO)
    two = 0
    for i in range(len(p)):
        mine = tip == i
        ref = _boundary_minima(V, p[i], RHO)
        got = np.sort(s[mine][s[mine] < RHO])
        assert got.shape == ref.shape, (i, p[i], got, ref)
        np.testing.assert_allclose(got, ref, atol=2e-6)
        # each contact's normal points from its boundary point to p, at its distance
        foot = p[i] - s[mine, None] * g[mine]
        np.testing.assert_allclose(shape.sdf(foot), 0.0, atol=1e-12)
        np.testing.assert_allclose(np.hypot(*g[mine].T), 1.0, atol=1e-12)
        two += len(got) >= 2
    assert two >= 10  # the corners were sampled
    # the Hessian of each contact's distance, by central differences of its gradient
    h = 1e-7
    for i in np.flatnonzero(np.bincount(tip) >= 2)[:20]:
        for k in np.flatnonzero(tip == i):
            foot = p[i] - s[k] * g[k]
            for ax in range(2):
                e = np.zeros(2)
                e[ax] = h
                gp = (p[i] + e - foot) / np.linalg.norm(p[i] + e - foot)
                gm = (p[i] - e - foot) / np.linalg.norm(p[i] - e - foot)
                if np.allclose(S[k], 0.0):  # an edge: the foot slides, the normal stays
                    continue
                np.testing.assert_allclose(S[k][:, ax], (gp - gm) / (2 * h), atol=1e-3 / s[k])


def test_a_disc_in_the_corner_of_the_ell_touches_both_walls():
    shape = builtin("T9")
    V = concave_polygon(shape)
    r = V[int(np.argmin(_turn(V)))]             # the reflex vertex
    centroid = np.zeros(2)
    out = (r - centroid) / np.linalg.norm(r - centroid)  # out of the notch, on its bisector
    p = (r + 0.9 * RHO * math.sqrt(2) * out)[None]
    tip, s, g, _ = object_contacts(shape, p, RHO)
    assert tip.tolist() == [0, 0]
    np.testing.assert_allclose(s, 0.9 * RHO, rtol=1e-12)
    assert abs(g[0] @ g[1]) < 1e-12                # the two walls' normals
    assert object_sdf2(shape, p)[0][0] == pytest.approx(0.9 * RHO, rel=1e-12)  # the sdf sees one


def test_potential_derivatives_with_a_tip_in_a_corner(check_potential_derivatives):
    spec = FractalSpec.from_params(n=2, rho=0.005)  # a tip this small comes to rest in the corner
    shape = builtin("T9")
    res = solve_grasp(spec, shape, (0.0, 0.0, 2.0944))
    u = np.concatenate([res.q, res.Theta])
    f = lambda u_, o: potential(spec, shape, u_[:3], u_[3:], order=o)
    r, _ = check_potential_derivatives(f, u, 1e-8, 1e-5)
    tips = r["tip"][r["active"]]
    assert len(tips) > len(set(tips.tolist()))      # a tip touches two walls here
    # the grasp map and hand Jacobian have a column / row per contact, = −∂δ/∂q, ∂δ/∂Θ
    tc = tip_contacts(spec, shape, res.Theta, res.q)
    G, JH = grasp_map(spec, shape, res.Theta, res.q), hand_jacobian(spec, shape, res.Theta, res.q)
    assert G.shape[1] == JH.shape[0] == len(tc["tip"]) == len(r["tip"])
    d = lambda T_, q_: tip_contacts(spec, shape, T_, q_)["delta"]
    Gn = np.stack([-(d(res.Theta, res.q + e) - d(res.Theta, res.q - e)) / (2e-7) for e in 1e-7 * np.eye(3)])
    np.testing.assert_allclose(G, Gn, atol=1e-6)
    JHn = np.stack([(d(res.Theta + e, res.q) - d(res.Theta - e, res.q)) / (2e-7)
                    for e in 1e-7 * np.eye(res.Theta.size)], axis=1)
    np.testing.assert_allclose(JH, JHn, atol=1e-6)


@pytest.mark.parametrize("obj", ["T9", "T10"])
def test_depth2_grasps_of_the_concave_shapes_all_converge(obj):
    """With one contact per tip, 12 of T9's 72 test poses and 46 of T10's failed to
    converge at n = 2 (a tip resting in a corner); every one converges now, or ends early
    where its outcome is decided (drained or ejected)."""
    spec = FractalSpec.from_params(n=2)
    shape = builtin(obj)
    poses = grasp_test_poses(shape)[::2]
    results = [solve_grasp(spec, shape, pose) for pose in poses]
    short = [(tuple(p), r.status) for p, r in zip(poses, results) if r.status in ("max_iter", "stalled")]
    assert not short, short
    assert sum(r.converged for r in results) >= len(results) // 2
    corner = sum(len(r.tips[r.delta > 0]) > len(set(r.tips[r.delta > 0].tolist())) for r in results)
    assert corner >= 3


def test_a_solve_converges_where_U_cannot_resolve_the_last_decrease():
    """Depth 3, T10 at 30°: the actuator term F_a·a ≈ 0.8 J hides decreases below ~1e-16 J,
    so the trust region used to collapse at 128× the gradient tolerance; judged by the
    projected gradient, the last steps go through and the grasp converges."""
    spec = FractalSpec.from_params(n=3)
    shape = builtin("T10")
    res = solve_grasp(spec, shape, (0.0, -0.01, math.radians(30)))
    assert res.converged
    r = potential(spec, shape, res.q, res.Theta, order=1)
    free = 3 + np.flatnonzero(np.abs(res.Theta[:-1]) < spec.theta_lim - 1e-9)
    scale = spec.F_a * shape.L
    assert np.abs(r["grad"][:3]).max() <= 1e-7 * scale and np.abs(r["grad"][free]).max() <= 1e-7 * scale
