"""Fractal Hand family (docs/model.md §7): kinematics, derivatives, stiffness, evaluation."""
import json
import math

import numpy as np
import pytest

from handopt.families.fractal.design import (
    N_ACTUATORS,
    FractalSpec,
    finger_fk,
    finger_jacobian,
    grasp_map,
    hand_fk,
    hand_jacobian,
    n_finger_joints,
    n_joints,
    n_tips,
    tip_contacts,
    tree,
)
from handopt.families.fractal.distance import object_sdf2
from handopt.families.fractal.evaluate import evaluate_fractal, grasp_test_poses, inspect_fractal
from handopt.families.fractal.grasp import potential, solve_grasp
from handopt.families.fractal.stiffness import STABLE_REL_TOL
from handopt.objects import builtin

H = 1e-6


def _touching_config(spec, shape, q, rng, min_contacts=2):
    """Random joints and an opening at which at least ``min_contacts`` tips overlap."""
    nj = n_finger_joints(spec)
    Theta = np.concatenate([rng.uniform(-0.4, 0.4, 2 * nj), [0.0]])
    for a in np.linspace(0.25, 0.0, 2000):
        Theta[-1] = a
        if (tip_contacts(spec, shape, Theta, q)["delta"] > 0).sum() >= min(min_contacts, 2 * n_tips(spec)):
            break
    Theta[-1] -= 5e-4
    return Theta


# ---------------------------------------------------------------- 1. Jacobians
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_jacobians_match_finite_differences(n):
    rng = np.random.default_rng(n)
    spec = FractalSpec.from_params(n=n)
    nj = n_finger_joints(spec)
    shape = builtin("T7")
    for _ in range(3):
        th = rng.uniform(-1.0, 1.0, nj)
        J = finger_jacobian(spec, th)
        assert J.shape == (3 * 2 ** (n - 1), 2 ** n - 1)
        Jn = np.empty_like(J)
        for g in range(nj):
            e = np.zeros(nj)
            e[g] = H
            fp, fm = finger_fk(spec, th + e), finger_fk(spec, th - e)
            d = np.concatenate([fp["points"] - fm["points"], (fp["tip_phi"] - fm["tip_phi"])[:, None]], 1)
            Jn[:, g] = (d / (2 * H)).ravel()
        np.testing.assert_allclose(J, Jn, atol=1e-6)
        # eq. 3 pattern: tip k's rows are non-zero exactly in its ancestors' columns
        anc = tree(n).anc
        nz = np.abs(J.reshape(-1, 3, nj)).sum(axis=1) > 0
        assert np.array_equal(nz, anc)
        assert np.all(J.reshape(-1, 3, nj)[:, 2, :][anc] == 1.0)
        assert anc.sum(axis=1).tolist() == [n] * n_tips(spec)

        q = np.array([0.002, -0.003, rng.uniform(0, np.pi)])
        Theta = _touching_config(spec, shape, q, rng)
        G, JH = grasp_map(spec, shape, Theta, q), hand_jacobian(spec, shape, Theta, q)
        assert G.shape == (3, 2 ** n) and JH.shape == (2 ** n, n_joints(spec))
        delta = lambda T_, q_: tip_contacts(spec, shape, T_, q_)["delta"]
        Gn = np.stack([-(delta(Theta, q + e) - delta(Theta, q - e)) / (2 * H) for e in H * np.eye(3)])
        JHn = np.stack([(delta(Theta + e, q) - delta(Theta - e, q)) / (2 * H)
                        for e in H * np.eye(Theta.size)], axis=1)
        np.testing.assert_allclose(G, Gn, atol=1e-6)
        np.testing.assert_allclose(JH, JHn, atol=1e-6)
        # net wrench of unit compressive forces = −∂U/∂q for the linear sum of overlaps
        fk = hand_fk(spec, Theta)
        assert fk["dc"].shape == (2 ** n, 2, n_joints(spec))


@pytest.mark.parametrize("n,contact", [(1, "hertz"), (2, "linear"), (3, "hertz"), (4, "hertz")])
def test_potential_gradient_and_hessian(n, contact, check_potential_derivatives):
    rng = np.random.default_rng(10 + n)
    spec = FractalSpec.from_params(n=n, contact=contact)
    for obj in ("T3", "T7", "T9"):
        shape = builtin(obj)
        q = np.array([0.001, 0.002, 0.4])
        Theta = _touching_config(spec, shape, q, rng, min_contacts=3)
        u = np.concatenate([q, Theta])
        f = lambda u_, o: potential(spec, shape, u_[:3], u_[3:], order=o)
        assert f(u, 0)["active"].sum() >= 2
        r, Hn = check_potential_derivatives(f, u, 1e-7, 1e-6)
        np.testing.assert_allclose(r["K1"] + r["K2"] + spec.k_s * np.diag(
            np.r_[0, 0, 0, np.ones(Theta.size - 1), 0]), r["hess"], atol=1e-9 * np.abs(Hn).max())


# converged grasps: settled with two joints on their stops (T5), settled in the T's corner,
# and two that stayed in place but let their preload drain
@pytest.mark.parametrize("obj,pose,at_limit", [("T5", (0.0, 0.0, 0.0), 2), ("T10", (0.0, -0.01, 0.0), 0),
                                               ("T4", (0.0, -0.01, math.pi / 2), 0),
                                               ("T9", (0.0, -0.01, math.radians(15)), 0)])
def test_settled_grasp_is_an_equilibrium_and_K_q_the_schur_complement(obj, pose, at_limit):
    """Recomputed from the potential at the settled state, by a plain solve: the free
    coordinates are at a stationary point, and K_q = H_qq − H_qf H_ff⁻¹ H_fq over the
    passive joints off their limits (the actuator and joints on a stop locked), torque
    scaled by 1/L."""
    spec = FractalSpec.from_params(n=3)
    shape = builtin(obj)
    res = solve_grasp(spec, shape, pose)
    assert res.converged and res.n_contacts >= 3
    assert int(np.sum(np.abs(res.Theta[:-1]) >= spec.theta_lim - 1e-9)) == at_limit
    r = potential(spec, shape, res.q, res.Theta, order=2)
    free = 3 + np.flatnonzero(np.abs(res.Theta[:-1]) < spec.theta_lim - 1e-9)
    g = r["grad"]
    scale = spec.F_a * max(shape.L, 0.01)
    assert np.abs(g[:3]).max() <= 1e-6 * scale and np.abs(g[free]).max() <= 1e-6 * scale
    Hm = r["hess"]
    Hqf = Hm[np.ix_([0, 1, 2], free)]
    K = Hm[:3, :3] - Hqf @ np.linalg.solve(Hm[np.ix_(free, free)], Hqf.T)
    D = np.diag([1.0, 1.0, 1.0 / shape.L])
    np.testing.assert_allclose(res.K_q, D @ K @ D, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(res.K1, D @ r["K1"][:3, :3] @ D, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.K2, D @ r["K2"][:3, :3] @ D, rtol=1e-12, atol=1e-12)
    assert res.lambda_min == pytest.approx(np.linalg.eigvalsh(D @ K @ D)[0], rel=1e-6, abs=1e-9)
    assert res.stable == (res.settled and res.lambda_min > STABLE_REL_TOL * np.abs(res.eigenvalues).max())


@pytest.mark.parametrize("n,contact", [(1, "hertz"), (2, "linear"), (3, "hertz"), (4, "hertz")])
def test_fused_potential_equals_the_composed_one(n, contact):
    """The one-kernel potential (what the solver calls) gives the floats of the kernels
    composed from Python, on convex, circular and concave objects, touching or not."""
    rng = np.random.default_rng(40 + n)
    spec = FractalSpec.from_params(n=n, contact=contact)
    touching = 0
    for obj in ("T1", "T3", "T6", "T9", "T10"):
        shape = builtin(obj)
        for _ in range(3):
            q = np.array([rng.uniform(-0.01, 0.01), rng.uniform(0.0, 0.02), rng.uniform(-3, 3)])
            Theta = _touching_config(spec, shape, q, rng, min_contacts=2)
            for order in (0, 1, 2):
                a = potential(spec, shape, q, Theta, order=order)
                b = potential(spec, shape, q, Theta, order=order, reference=True)
                assert a.keys() == b.keys()
                for key in a:
                    assert np.array_equal(a[key], b[key]), (obj, order, key)
            touching += int(a["active"].any())
    assert touching >= 12


# (n, object, test pose index): stable grasps, corner grasps of the L and the T, grasps
# whose preload drained (one converged in place, others stopped by the energy floor), and
# a solve stopped where the object slid SETTLE_BOUND·L away
SOLVER_CASES = [(2, "T9", 10), (3, "T3", 5), (3, "T3", 10), (3, "T10", 20), (4, "T4", 20), (2, "T9", 3)] + \
    [(4, "T5", 4)]


def test_compiled_grasp_solver_takes_the_reference_solvers_steps():
    """The compiled trust-region Newton
    (:func:`handopt.families.fractal.kernels.trust_region.newton_grasp`) against the Python
    one over the composed potential: the same iterations and the same end state, to 1e-9."""
    kinds = set()
    for n, obj, k in SOLVER_CASES:
        spec, shape = FractalSpec.from_params(n=n), builtin(obj)
        pose = grasp_test_poses(shape)[k]
        a = solve_grasp(spec, shape, pose)
        b = solve_grasp(spec, shape, pose, reference=True)
        assert (a.status, a.converged, a.stable, a.n_contacts) == (b.status, b.converged, b.stable, b.n_contacts)
        assert a.iterations == b.iterations > 20
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.Theta, b.Theta, rtol=0, atol=1e-12)
        assert a.lambda_min == pytest.approx(b.lambda_min, rel=1e-9, abs=1e-9)
        assert a.preload == pytest.approx(b.preload, rel=1e-9, abs=1e-12)
        kinds.add("stable" if a.stable else a.status)
    assert {"ejected", "stable", "drained"} <= kinds


def test_minimise_falls_back_to_lbfgsb_when_the_given_newton_stalls():
    """With a compiled Newton passed in, a stall short of convergence still goes through
    the bounded L-BFGS-B and a second Newton, whose iterations add up."""
    from handopt.families.fractal.solver import minimise

    target = np.array([0.3, -0.2])
    fun = lambda z, order: (float(((z - target) ** 2).sum()), 2 * (z - target))[:order + 1]  # noqa: E731
    calls = []

    def newton(z):
        calls.append(np.array(z))
        return (z, False, 7) if len(calls) == 1 else (z, bool(np.abs(z - target).max() < 1e-6), 3)

    lo, hi, box = np.full(2, -1.0), np.full(2, 1.0), np.full(2, 0.1)
    res = minimise(fun, np.zeros(2), lo, hi, box, 1e-9, newton=newton)
    assert len(calls) == 2 and res.converged and res.iterations == 10 and res.reason == "converged"
    np.testing.assert_allclose(calls[1], target, atol=1e-6)  # L-BFGS-B ran in between
    calls.clear()
    res = minimise(fun, np.zeros(2), lo, hi, box, 1e-9, stop=lambda z, U: "ejected", newton=newton)
    assert len(calls) == 1 and not res.converged and res.iterations == 7  # stopped: no fallback
    assert res.reason == "ejected"
    calls.clear()
    stalled = lambda z: (z, False, 5)  # noqa: E731
    res = minimise(fun, np.zeros(2), lo, hi, box, 1e-9, newton=stalled)
    assert not res.converged and res.iterations == 10 and res.reason == "stalled"


def test_object_sdf_kernel_matches_objects():
    rng = np.random.default_rng(0)
    for i in range(1, 11):
        shape = builtin(f"T{i}")
        p = rng.normal(size=(500, 2)) * 0.04
        s, g, _ = object_sdf2(shape, p)
        np.testing.assert_allclose(s, shape.sdf(p), atol=1e-12)
        out = s > 1e-4
        np.testing.assert_allclose(g[out], shape.sdf_grad(p)[out], atol=1e-9)


# ---------------------------------------------------------------- 2. joint count
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_joint_count(n):
    spec = FractalSpec.from_params(n=n)
    assert n_joints(spec) == 2 ** (n + 1) - 1
    assert N_ACTUATORS == 1
    assert n_joints(spec) == 2 * n_finger_joints(spec) + N_ACTUATORS
    assert len(spec.d_w) == len(spec.d_p) == n - 1
    fk = hand_fk(spec, np.zeros(n_joints(spec)))
    assert fk["centres"].shape == (2 ** n, 2)
    assert finger_jacobian(spec, np.zeros(2 ** n - 1)).shape == (3 * 2 ** (n - 1), 2 ** n - 1)


def test_spec_defaults_and_validation():
    s = FractalSpec.from_params(n=4)
    assert s.d_w == pytest.approx((0.04, 0.02, 0.01)) and s.d_p == pytest.approx((0.02, 0.01, 0.005))
    assert (s.r, s.rho, s.k_c, s.F_a, s.k_s, s.opening_max) == (0.01, 0.02, 1e6, 10.0, 1e-3, 0.3)
    assert s.rho >= s.r  # the paper's "relatively flat fingertips" (docs/model.md §7)
    assert s.theta_lim == pytest.approx(math.radians(60))
    with pytest.raises(ValueError):
        FractalSpec.from_params(n=0)
    with pytest.raises(ValueError):
        FractalSpec.from_params(n=2, contact="coulomb")
    with pytest.raises(ValueError):
        FractalSpec(n=3, d_w=(0.04,), d_p=(0.02,))


# ---------------------------------------------------------------- 3. stiffness propositions
@pytest.mark.parametrize("obj", ["T1", "T2"])
def test_circle_rotational_stiffness_is_zero(obj):
    shape = builtin(obj)
    seen = 0
    for n in (2, 3, 4):
        for y in (0.0, 0.01):
            r = solve_grasp(FractalSpec.from_params(n=n), shape, (0.0, y, 0.0))
            if r.n_contacts == 0:
                continue
            seen += 1
            scale = np.abs(r.K_q).max()
            assert scale > 0
            assert np.abs(r.K_q[2, :]).max() <= 1e-9 * scale
            assert np.abs(r.K_q[:, 2]).max() <= 1e-9 * scale
            assert np.abs(r.K1[2, :]).max() <= 1e-9 * np.abs(r.K1).max()
    assert seen >= 2


def _normals_parallel(N):
    return bool(np.all(np.abs(N[:, 0] * N[0, 1] - N[:, 1] * N[0, 0]) < 1e-6))


@pytest.mark.parametrize("obj", ["T3", "T4", "T7"])
def test_first_order_stiffness_definite_with_many_contacts(obj):
    """Prop. 6: > 4 contacts in a non-exceptional pattern ⇒ K¹ positive definite.

    Exceptional patterns (contacts on parallel faces, all normals parallel) are skipped.
    With the default geometry the ellipse's settled grasps keep ≤ 4 contacts up to n = 4,
    so depth 5 is included to reach the proposition's premise.
    """
    shape = builtin(obj)
    checked = 0
    for n in (3, 4, 5):
        if checked >= 3:
            break
        for pose in grasp_test_poses(shape):
            r = solve_grasp(FractalSpec.from_params(n=n), shape, pose)
            act = r.delta > 0
            if r.n_contacts <= 4 or _normals_parallel(r.normals[act]):
                continue
            w = np.linalg.eigvalsh(r.K1)
            assert w[0] > 1e-6 * w[-1], (n, pose, w)
            checked += 1
    assert checked >= 2


@pytest.mark.parametrize("obj", ["T3", "T4", "T7"])
def test_first_order_stiffness_singular_for_n1(obj):
    shape = builtin(obj)
    spec = FractalSpec.from_params(n=1)
    seen = 0
    for pose in grasp_test_poses(shape)[::3]:
        r = solve_grasp(spec, shape, pose)
        if r.n_contacts == 0:
            continue
        assert r.n_contacts <= 2
        w = np.linalg.eigvalsh(r.K1)
        assert w[0] <= 1e-9 * max(w[-1], 1e-30)
        # K¹ = Σ f' ∇δ∇δᵀ: rank at most the number of contacts
        assert int(np.sum(w > 1e-9 * max(w[-1], 1e-30))) <= r.n_contacts
        # and two frictionless contacts never hold these shapes (the depth trend below)
        assert not r.stable, (obj, pose, r.eigenvalues)
        seen += 1
    assert seen >= 1


# ---------------------------------------------------------------- 4. depth trend
def test_stable_fraction_rises_from_n1_to_n3():
    """Two frictionless point contacts never hold a polygon or an ellipse; deeper trees do
    hold some. At the default k_s = 1e-3 N·m/rad they hold the square only (the fingers
    pivot on their base joints and drain most grasps, docs/model.md §7); with joint springs
    of 0.1 N·m/rad the rectangle and the ellipse too."""
    table = {}
    for obj, k_s in (("T3", 1e-3), ("T4", 0.1), ("T7", 0.1)):
        shape = builtin(obj)
        table[obj] = [evaluate_fractal(FractalSpec.from_params(n=n, k_s=k_s), shape)["stable_fraction"]
                      for n in (1, 3)]
    print("stable_fraction n=1,3:", table)
    for obj, (s1, s3) in table.items():
        assert s1 == 0.0, obj
        assert s3 > s1, obj


# ---------------------------------------------------------------- 5. all objects
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_every_object_evaluates(n):
    spec = FractalSpec.from_params(n=n)
    for i in range(1, 11):
        m = evaluate_fractal(spec, builtin(f"T{i}"), offsets=(0.0, 0.01), angle_step=math.radians(90))
        assert set(m) >= {"stable_fraction", "mean_min_stiffness", "mean_contacts",
                          "mean_displacement", "settled_fraction", "n_poses", "eval_seconds"}
        for k, v in m.items():
            assert np.isfinite(v), (i, k, v)
        assert 0.0 <= m["stable_fraction"] <= m["settled_fraction"] <= 1.0
        assert m["mean_min_stiffness"] >= 0.0


def test_test_poses():
    assert grasp_test_poses(builtin("T1")).shape == (3, 3)            # circle: one orientation
    assert grasp_test_poses(builtin("T3")).shape == (3 * 6, 3)        # 90° period / 15°
    assert grasp_test_poses(builtin("T4")).shape == (3 * 12, 3)
    assert grasp_test_poses(builtin("T9")).shape == (3 * 24, 3)
    assert set(grasp_test_poses(builtin("T3"))[:, 1]) == {-0.01, 0.0, 0.01}


def test_inspect_is_json_and_consistent():
    spec = FractalSpec.from_params(n=3)
    d = inspect_fractal(spec, builtin("T5"), pose=(0.0, 0.0, 0.0))
    json.dumps(d)
    assert len(d["theta_finger1"]) == len(d["theta_finger2"]) == 7
    assert np.array(d["K_q"]).shape == (3, 3)
    assert d["n_contacts"] == len(d["contacts"]["forces"])
    K = np.array(d["K_q"])
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
    assert d["stable"] is True and d["status"] == "settled"  # eight contacts on the triangle
    assert sum(d["contacts"]["forces"]) == pytest.approx(d["preload"]) and d["preload"] >= d["preload_bound"]
    assert d["lambda_min"] > STABLE_REL_TOL * max(abs(e) for e in d["eigenvalues"])
