"""The compiled grasp (handopt.families.fractal.kernels.grasp) against the staged Python
path of solve_grasp that it replaces: the same steps, the same result."""
import dataclasses
import math

import numpy as np
import pytest

import handopt.families.fractal.grasp as grasp
from handopt.families.fractal import stiffness
from handopt.families.fractal.design import FractalSpec
from handopt.families.fractal.evaluate import grasp_test_poses
from handopt.families.fractal.kernels import grasp as kernel
from handopt.objects import BUILTIN_IDS, builtin

# (depth, object, test pose index): a circle, convex polygons, the concave L and T, each
# outcome (settled, drained, ejected), and every depth the study config sweeps
CASES = [(1, "T3", 0), (2, "T1", 1), (2, "T9", 10), (2, "T9", 3), (3, "T3", 5), (3, "T3", 10), (3, "T10", 20),
         (4, "T4", 20), (2, "T7", 3), (4, "T5", 4)]


def _staged(spec, shape, pose, monkeypatch):
    """solve_grasp through its Python stages (compiled Newton, Python around it)."""
    with monkeypatch.context() as m:
        m.setattr(grasp, "_solve_compiled", lambda *a: None)
        return grasp.solve_grasp(spec, shape, pose)


def _assert_same(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name in ("K_q", "eigenvalues", "lambda_min"):
            # LAPACK through numba's build, not scipy's: equal here, allowed the last bits
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12 * max(1.0, np.max(np.abs(y))), err_msg=f.name)
        elif isinstance(x, np.ndarray):
            assert x.dtype == np.asarray(y).dtype and np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


@pytest.mark.parametrize("n,obj,k", CASES)
def test_compiled_grasp_equals_the_staged_path(n, obj, k, monkeypatch):
    spec, shape = FractalSpec.from_params(n=n), builtin(obj)
    pose = grasp_test_poses(shape)[k]
    a = grasp.solve_grasp(spec, shape, pose)
    b = _staged(spec, shape, pose, monkeypatch)
    _assert_same(a, b)
    assert a.iterations > 5


@pytest.mark.parametrize("seed", range(12))
def test_compiled_grasp_equals_the_staged_path_on_random_designs(seed, monkeypatch):
    """Beyond the defaults: random depths, link sizes, tips (ρ below and above r), springs,
    contact stiffness and law, closing force, joint limits and openings, on a random
    object and test pose moved off the grid."""
    rng = np.random.default_rng(seed)
    spec = FractalSpec.from_params(
        n=int(rng.integers(1, 5)), d_w=rng.uniform(0.02, 0.06), d_p=rng.uniform(0.01, 0.03),
        level_scale=rng.uniform(0.4, 0.7), r=rng.uniform(0.005, 0.015), rho=rng.uniform(0.003, 0.03),
        k_s=10 ** rng.uniform(-4, 0), k_c=10 ** rng.uniform(5, 7), F_a=rng.uniform(2, 20),
        theta_lim=math.radians(rng.uniform(20, 90)), opening_max=rng.uniform(0.15, 0.3),
        contact=str(rng.choice(["hertz", "linear"])))
    shape = builtin(str(rng.choice(BUILTIN_IDS)))
    poses = grasp_test_poses(shape)
    pose = poses[int(rng.integers(len(poses)))] + np.array([0.0, rng.uniform(-0.01, 0.01), 0.0])
    _assert_same(grasp.solve_grasp(spec, shape, pose), _staged(spec, shape, pose, monkeypatch))


def test_compiled_grasp_outcomes_cover_the_cases():
    seen = set()
    for n, obj, k in CASES:
        shape = builtin(obj)
        r = grasp.solve_grasp(FractalSpec.from_params(n=n), shape, grasp_test_poses(shape)[k])
        seen.add("stable" if r.stable else r.status)
    assert {"stable", "drained", "ejected"} <= seen


def test_a_missed_object_is_reported_as_by_the_stages(monkeypatch):
    """Far off the closing axis the straight hand never touches: no stage runs."""
    spec, shape = FractalSpec.from_params(n=2), builtin("T3")
    a = grasp.solve_grasp(spec, shape, (0.0, 0.2, 0.0))
    assert a.status == "missed" and a.iterations == 0 and not a.converged
    _assert_same(a, _staged(spec, shape, (0.0, 0.2, 0.0), monkeypatch))


def test_a_stage_needing_the_fallback_hands_the_pose_to_the_stages(monkeypatch):
    """grasp_pose reports done=False where L-BFGS-B would run; solve_grasp then takes the
    Python stages for that pose (which run the fallback)."""
    spec, shape = FractalSpec.from_params(n=2), builtin("T9")
    pose = grasp_test_poses(shape)[10]
    calls = []

    def not_done(*args):
        calls.append(1)
        out = kernel.grasp_pose(*args)
        return (False,) + out[1:]

    monkeypatch.setattr(grasp, "grasp_pose", not_done)
    a = grasp.solve_grasp(spec, shape, pose)
    monkeypatch.undo()
    assert calls == [1]
    _assert_same(a, _staged(spec, shape, pose, monkeypatch))


def test_kernel_constants_agree_with_the_python_path():
    assert kernel.STABLE_REL_TOL == stiffness.STABLE_REL_TOL
    assert set(kernel.REASONS) <= set(grasp.STATUSES) | {"converged"}
