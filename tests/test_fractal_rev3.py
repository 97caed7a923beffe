"""Fractal model revision 3 (docs/model.md §7): flat tips, the preload rule, Prop. 6 over
random designs, the early stops of the release stage."""
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from handopt.cli.main import main
from handopt.families.fractal import grasp as grasp_mod
from handopt.families.fractal.design import FractalSpec, reach
from handopt.families.fractal.evaluate import evaluate_fractal, grasp_test_poses
from handopt.families.fractal.grasp import PRELOAD_SHARE, potential, solve_grasp
from handopt.objects import builtin


# ---------------------------------------------------------------- the inverted pendulum
@pytest.mark.parametrize("obj,half,r_O", [("T3", 0.025, math.inf), ("T2", 0.04, 0.04)])
def test_tip_link_with_r_above_rho_is_an_inverted_pendulum(obj, half, r_O):
    """n = 1, the tip pressed straight on the object's face with force f: the tip joint's
    stiffness is k_s − f e (1 + e/(ρ + r_O − δ)), e = r − ρ (closed form). With r > ρ and
    small k_s it is negative above f* = k_s / (e (1 + e/(ρ + r_O))) ≈ 0.2 N, so a closing
    hand folds its tips to their joint limits; with ρ ≥ r it is positive at any load and
    the tips stay straight."""
    shape = builtin(obj)
    for rho in (0.005, 0.02):
        spec = FractalSpec.from_params(n=1, r=0.01, rho=rho, k_s=1e-3)
        e = spec.r - rho
        f_star = spec.k_s / (e * (1 + e / (rho + r_O))) if e > 0 else math.inf
        for delta in (1e-6, 1e-5, 1e-4):           # tip loads 0.001, 0.032 and 1 N
            a = 2 * (e + half + rho - delta)        # finger 1's tip centre at x = −(half + ρ − δ)
            res = potential(spec, shape, np.zeros(3), np.array([0.0, 0.0, a]), order=2)
            f = spec.k_c * delta ** 1.5
            np.testing.assert_allclose(res["force"], [f, f], rtol=1e-6)
            k_rot = spec.k_s - f * e * (1 + e / (rho + r_O - delta))
            assert res["hess"][3, 3] == pytest.approx(k_rot, rel=1e-6)
            assert res["hess"][4, 4] == pytest.approx(k_rot, rel=1e-6)       # the mirror finger
            assert (k_rot < 0) == (f > f_star)
        assert (f_star < 0.25) == (rho < spec.r)
        # the closing stage (object held) of the hand at F_a = 10 N, 50 × f*
        ell = max(reach(spec), shape.L)
        Theta, st = grasp_mod._close(spec, shape, grasp_mod.shape_arrays(shape), np.zeros(3), 1, ell,
                                     grasp_mod.STEP_ANGLE, grasp_mod.STEP_LENGTH / ell, 1e-9 * spec.F_a * ell, False)
        assert st.converged
        if rho < spec.r:
            np.testing.assert_allclose(np.abs(Theta[:2]), spec.theta_lim, rtol=1e-9)   # folded onto the stop
        else:
            np.testing.assert_allclose(Theta[:2], 0.0, atol=1e-9)                      # straight, stable


# ---------------------------------------------------------------- the preload rule
def _inspect(design: dict, obj: str, pose: tuple) -> dict:
    r = CliRunner().invoke(main, ["inspect", "--design", json.dumps(design), "--object", obj,
                                  "--pose", *map(str, pose)])
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


def test_inspected_settled_grasp_carries_the_preload_and_a_drained_one_is_not_settled():
    """Read back through ``handopt inspect``: a settled grasp's contact forces sum to at
    least PRELOAD_SHARE·F_a; a grasp that stayed in place but kept less is reported as
    drained and not settled, and the rule is stated."""
    held = _inspect({"family": "fractal", "n": 3}, "T3", (0.0, 0.0, math.radians(15)))
    assert held["settled"] and held["status"] == "settled"
    assert held["preload_bound"] == pytest.approx(PRELOAD_SHARE * 10.0)
    assert sum(held["contacts"]["forces"]) >= held["preload_bound"]
    assert sum(held["contacts"]["forces"]) == pytest.approx(held["preload"], rel=1e-12)
    assert "10%" in held["settle_rule"] and "F_a" in held["settle_rule"]
    # the square squarely between the tips: the fingers fold open as it slides 6 mm,
    # until 8 contacts keep 0.04 N of the 20 N they carried when the hand closed
    drained = _inspect({"family": "fractal", "n": 3}, "T3", (0.0, 0.0, 0.0))
    assert drained["displacement"] < builtin("T3").L
    assert not drained["settled"] and not drained["stable"] and drained["status"] == "drained"
    assert sum(drained["contacts"]["forces"]) < drained["preload_bound"]


def test_mean_preload_is_the_mean_settled_preload():
    spec, shape = FractalSpec.from_params(n=2), builtin("T9")
    offsets, step = (0.0, -0.01), math.radians(45)
    m = evaluate_fractal(spec, shape, offsets=offsets, angle_step=step)
    res = [solve_grasp(spec, shape, p) for p in grasp_test_poses(shape, offsets, step)]
    assert any(r.settled for r in res) and not all(r.settled for r in res)
    assert m["mean_preload"] == pytest.approx(np.mean([r.preload if r.settled else 0.0 for r in res]), rel=1e-12)
    assert m["settled_fraction"] == pytest.approx(np.mean([r.settled for r in res]))
    for r in res:
        assert r.settled == (r.status == "settled")
        assert not r.settled or (r.converged and r.preload >= PRELOAD_SHARE * spec.F_a
                                 and r.displacement < grasp_mod.SETTLE_BOUND * shape.L)
        assert r.preload == pytest.approx(float(r.force[r.delta > 0].sum()), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("n,obj,k", [(2, "T4", 1), (3, "T4", 5), (2, "T9", 12)])
def test_energy_floor_stops_only_grasps_that_would_drain(monkeypatch, n, obj, k):
    """The release stage stops once U − F_a·a is below half the least contact energy that
    could carry the preload bound; solving on without that floor ends drained as well."""
    spec, shape = FractalSpec.from_params(n=n), builtin(obj)
    pose = grasp_test_poses(shape)[k]
    early = solve_grasp(spec, shape, pose)
    monkeypatch.setattr(grasp_mod, "_least_contact_energy", lambda *a: -np.inf)
    full = solve_grasp(spec, shape, pose)
    assert early.status == "drained" and not early.converged
    assert full.status == "drained" and full.converged and full.preload < PRELOAD_SHARE * spec.F_a
    assert full.iterations > early.iterations


# ---------------------------------------------------------------- Proposition 6
def _exceptional(points, normals, L) -> bool:
    """All contact normals parallel, or all normal lines through one point (a circle's
    centre): the paper's exceptional patterns, from the contact geometry alone."""
    n0 = normals[0]
    if np.all(np.abs(normals[:, 0] * n0[1] - normals[:, 1] * n0[0]) < 1e-6):
        return True
    # the point nearest all normal lines (least squares), and its distance to each
    P = np.eye(2)[None] - normals[:, :, None] * normals[:, None, :]
    c = np.linalg.lstsq(P.sum(0), np.einsum("kij,kj->i", P, points), rcond=None)[0]
    return bool(np.max(np.abs(np.einsum("kij,kj->ki", P, points - c))) < 1e-6 * L)


def test_first_order_stiffness_definite_over_random_deep_flat_tip_designs():
    """Prop. 6: for 20 random designs with ρ ≥ r and n ≥ 3, every settled grasp with more
    than four contacts in a non-exceptional pattern has K¹ positive definite."""
    rng = np.random.default_rng(6)
    objects = ("T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10")
    checked = settled = 0
    for i in range(20):
        r = rng.uniform(0.006, 0.012)
        spec = FractalSpec.from_params(n=int(rng.integers(3, 5)), d_w=rng.uniform(0.03, 0.05),
                                       d_p=rng.uniform(0.015, 0.025), level_scale=rng.uniform(0.45, 0.6), r=r,
                                       rho=rng.uniform(r, 0.03), k_s=10 ** rng.uniform(-4, 0),
                                       F_a=rng.uniform(5.0, 15.0))
        assert spec.rho >= spec.r and spec.n >= 3
        shape = builtin(objects[i % len(objects)])
        poses = grasp_test_poses(shape)
        for pose in poses[rng.choice(len(poses), size=6, replace=False)]:
            g = solve_grasp(spec, shape, pose)
            if not g.settled:
                continue
            settled += 1
            act = g.delta > 0
            if g.n_contacts <= 4 or _exceptional(g.points[act], g.normals[act], shape.L):
                continue
            w = np.linalg.eigvalsh(g.K1)
            assert w[0] > 1e-6 * w[-1], (i, spec, pose, w)
            checked += 1
    print(f"{settled} settled grasps, {checked} with more than four contacts, non-exceptional")
    assert checked >= 5
