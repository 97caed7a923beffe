"""The fast scoring path (serial/scoring.py) against the straightforward one (testing/slow_scores.py)."""
import math

import numpy as np
import pytest

from handopt.config import Constants, Resolution
from handopt.families.serial.ball import ball_radius
from handopt.families.serial.caging import _barrier_unionfind, escape_barrier
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.evaluate import field_for
from handopt.families.serial.kernels.hull import hull_work
from handopt.families.serial.kernels.scoring import REL_TOL, caged_at, pose_radius
from handopt.families.serial.metrics import METRICS
from handopt.families.serial.minkowski import explicit_minkowski_radius
from handopt.families.serial.scoring import field_scores, pose_arrays, radius_fast
from handopt.families.serial.wrench_sets import PoseWrenches
from handopt.objects import builtin
from handopt.testing.slow_scores import slow_scores as _scores

C = Constants()
RES = Resolution(joint_samples=6, pose_step=0.02, angle_step=math.radians(30), commands=32)
DESIGNS = [SerialDesign("RRR", 0.08, (0.05, 0.04, 0.03), (0.0, 0.3, 0.3)),
           SerialDesign("RR", 0.06, (0.06, 0.05), (0.2, 0.5)),
           SerialDesign("RRP", 0.08, (0.05, 0.04, 0.03), (0.1, 0.4, 0.0)),
           SerialDesign("PRR", 0.10, (0.04, 0.05, 0.04), (0.0, 0.3, 0.4))]
OBJECTS = ["T1", "T3", "T7", "T9"]
_cache = {}


def real_case(di, oid):
    if (di, oid) not in _cache:
        shape = builtin(oid)
        _cache[di, oid] = (shape, field_for(DESIGNS[di], shape, RES, C, 0, f"fast{di}"))
    return _cache[di, oid]


def fast_args(ev, shape):
    return (ev.field.E, ev.field.feasible, ev.field.grid, ev.sets, C.eps_cage)


# --- (1) real fields: every metric, and every pose -------------------------------------
@pytest.mark.parametrize("oid", OBJECTS)
@pytest.mark.parametrize("di", range(len(DESIGNS)))
def test_field_scores_match_reference_path(di, oid):
    shape, ev = real_case(di, oid)
    assert ev is not None
    ref = _scores(ev)
    out = field_scores(*fast_args(ev, shape))
    assert set(out) == set(METRICS)
    for m in METRICS:
        assert abs(out[m] - ref[m]) <= 1e-12, m


@pytest.mark.parametrize("di,oid", [(0, "T9"), (2, "T1"), (1, "T3")])
def test_per_pose_radii_and_cages_match(di, oid):
    shape, ev = real_case(di, oid)
    g = ev.field.grid
    mask = np.broadcast_to(g.test[:, :, None], g.shape)
    W, caged, feas = ev.W[:, mask], ev.caged[:, mask], ev.field.feasible[mask]
    r, rc, cg, fe, _ = pose_arrays(*fast_args(ev, shape))
    assert np.array_equal(fe, feas)
    assert np.array_equal(cg, caged.any(axis=0) & feas)
    s = ev.sets
    for p in range(W.shape[1]):
        ref = explicit_minkowski_radius(s.left[s.off_left[p]:s.off_left[p + 1]],
                                        s.right[s.off_right[p]:s.off_right[p + 1]]) if feas[p] else 0.0
        ref_c = ball_radius(W[caged[:, p], p]) if feas[p] and caged[:, p].any() else 0.0
        assert abs(r[p] - ref) <= 1e-12 and abs(rc[p] - ref_c) <= 1e-9 * max(1.0, ref_c), p


def test_real_cases_are_not_vacuous():
    """The cases above must score: non-zero radii (free and held), cages. (The strict
    variant, over the few sampled pairs caged at a pose, is 0 here: docs/model.md §6;
    the synthetic cases below exercise it.)"""
    outs = {(di, oid): _scores(real_case(di, oid)[1]) for di in range(len(DESIGNS)) for oid in OBJECTS}
    assert sum(o["manipulability"] > 0 for o in outs.values()) >= 12
    assert min(o["cageable_fraction"] for o in outs.values()) > 0
    # the 2-D wrench space (a circle, T1) scores too, not only the 3-D one
    assert builtin("T1").symmetry_order == 0
    assert sum(outs[di, "T1"]["manipulability"] > 0 for di in range(len(DESIGNS))) >= 2


def test_barrier_and_wrenches_of_real_fields():
    """The flood barrier is the union–find's; the sampled pairs' wrenches at the test poses
    are their fingers' rows in the wrench sets (computed apart, on palm-shared poses)."""
    for di, oid in [(0, "T9"), (3, "T7"), (2, "T1")]:
        shape, ev = real_case(di, oid)
        E, F = ev.field.E, ev.field.feasible
        assert np.array_equal(escape_barrier(E, F), _barrier_unionfind(E, F))
        g = ev.field.grid
        mask = np.broadcast_to(g.test[:, :, None], g.shape)
        W, feas, s = ev.W[:, mask], F[mask], ev.sets
        for p in np.flatnonzero(feas):
            pair = s.left[s.row_left[p]] + s.right[s.row_right[p]]
            # the same kernel on poses rounded to 1e-12 m: boundary points move within their
            # tolerance (2**-iters of a cell), which moves a wrench by up to ~1e-8 of its size
            scale = np.abs(W[:, p]).max(axis=1, keepdims=True)
            assert (np.abs(pair - W[:, p]) <= 1e-7 * scale + 1e-12).all()
            # every sampled pair's finger wrench is one of the finger's set
            assert (s.off_left[p] <= s.row_left[p]).all() and (s.row_left[p] < s.off_left[p + 1]).all()
        assert not np.isnan(W[:, feas]).any() and np.isnan(W[:, ~feas]).all()


# --- (2) synthetic fields: the flood barrier == the union–find barrier -------------------
def synthetic_field(rng, C_, nx, ny, nt):
    E = rng.uniform(0, 1, (C_, nx, ny, nt))
    E = np.round(E * rng.choice([4, 10, 1000]), 0) / 10  # repeated values
    E[rng.random(E.shape) < rng.uniform(0.1, 0.7)] = 0.0  # zero plateaus
    k = rng.integers(0, C_)
    E[k] = np.round(np.hypot(*np.meshgrid(np.arange(nx) - nx / 2, np.arange(ny) - ny / 2,
                                          indexing="ij")), 0)[:, :, None] * np.ones(nt)  # a bowl
    E[(k + 1) % C_] = 1.0 - E[k] / E[k].max()  # a hill
    feas = rng.random((nx, ny, nt)) > rng.uniform(0.0, 0.4)  # infeasible holes
    if rng.random() < 0.3:
        feas[nx // 2 - 1:nx // 2 + 2, :, :] = False  # a wall
    E[:, ~feas] = np.inf
    return E, feas


@pytest.mark.parametrize("seed", range(40))
def test_flood_barrier_equals_unionfind(seed):
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(2, 12)), int(rng.integers(2, 12))
    nt = int(rng.choice([1, 2, 3, 5, 8]))
    E, feas = synthetic_field(rng, 6, nx, ny, nt)
    B = escape_barrier(E, feas)
    assert np.array_equal(B, _barrier_unionfind(E, feas))  # bit for bit, +inf included
    eps = float(rng.choice([1e-3, 0.05, 0.1, 0.0, -0.01]))
    tidx = np.flatnonzero(rng.random(nx * ny * nt) < 0.5)
    with np.errstate(invalid="ignore"):
        ref = (feas[None] & (B - E >= eps)).reshape(6, -1)[:, tidx]
    got = caged_at(E.reshape(6, -1), feas.ravel(), nx, ny, nt, tidx, eps)
    assert np.array_equal(got, ref)


def test_flood_barrier_has_cages():
    """The synthetic cases must contain real cages (B > E) and unreachable pockets."""
    deep = pockets = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        nx, ny = int(rng.integers(2, 12)), int(rng.integers(2, 12))
        nt = int(rng.choice([1, 2, 3, 5, 8]))
        E, feas = synthetic_field(rng, 6, nx, ny, nt)
        B = escape_barrier(E, feas)
        fin = np.isfinite(E)
        deep += int((B[fin] > E[fin]).sum())
        pockets += int((np.isinf(B) & fin).sum())
    assert deep > 100 and pockets > 0


def _synthetic_sets(rng, T, C_, D):
    """Random finger wrench sets (with the zero row first, as the kernel gives them) and
    sampled-command rows over T test poses."""
    parts = []
    for _ in range(2):
        sizes = rng.integers(1, 30, T)
        off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        X = rng.normal(0, rng.uniform(0.1, 3.0), (off[-1], D))
        X[off[:-1]] = 0.0
        rows = off[:-1, None] + (rng.random((T, C_)) * sizes[:, None]).astype(np.int64)
        parts += [X, off, rows]
    return PoseWrenches(*parts)


def test_synthetic_field_scores_match():
    """field_scores on synthetic fields and wrench sets, against the barrier, the explicit
    Minkowski sum and ball_radius pose by pose."""
    from handopt.families.serial.grids import PoseGrid
    from handopt.families.serial.metrics import aggregate
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        nx, ny, nt = 9, 8, int(rng.choice([1, 4]))
        E, feas = synthetic_field(rng, 24, nx, ny, nt)
        E = np.where(feas, E * rng.uniform(0.01, 0.2) + rng.normal(0, 0.02, E.shape) ** 2, np.inf)
        test = np.zeros((nx, ny), bool)
        test[1:-1, 1:-1] = True
        grid = PoseGrid(np.arange(nx) * 0.01, np.arange(ny) * 0.01, np.arange(nt) * 2 * np.pi / nt,
                        2 * np.pi if nt > 1 else 0.0, test)
        eps = 1e-3
        D = 2 if nt == 1 else 3
        T = int(test.sum()) * nt
        sets = _synthetic_sets(rng, T, 24, D)
        with np.errstate(invalid="ignore"):
            caged = feas[None] & (escape_barrier(E, feas) - E >= eps)
        per = []
        p = 0
        for i, j in zip(*np.nonzero(test)):
            for t in range(nt):
                f = bool(feas[i, j, t])
                c = caged[:, i, j, t]
                WL = sets.left[sets.off_left[p]:sets.off_left[p + 1]]
                WR = sets.right[sets.off_right[p]:sets.off_right[p + 1]]
                Wc = sets.left[sets.row_left[p, c]] + sets.right[sets.row_right[p, c]]
                per.append({"feasible": f, "cageable": bool(c.any()) and f,
                            "radius": explicit_minkowski_radius(WL, WR) if f else 0.0,
                            "radius_caged": ball_radius(Wc) if f and c.any() else 0.0})
                p += 1
        ref = aggregate(per)
        out = field_scores(E, feas, grid, sets, eps)
        for m in METRICS:
            assert abs(out[m] - ref[m]) <= 1e-12, (seed, m)
        assert ref["manipulability_free"] > 0 and ref["manipulability_caged"] > 0


# --- (3) ball radius: fast path == ball_radius ---------------------------------------------
def point_set(rng, kind, D):
    m = int(rng.integers(D + 1, 300))
    if kind == "gauss":
        X = rng.normal(size=(m, D)) + rng.normal(scale=0.5, size=D)
    elif kind == "duplicates":
        base = rng.normal(size=(int(rng.integers(D + 1, 20)), D))
        X = base[rng.integers(0, len(base), m)]
    elif kind == "zeros":  # many exact zero wrenches, as commands that do not touch give
        X = rng.normal(size=(m, D))
        X[rng.random(m) < 0.5] = 0.0
    elif kind == "lattice":  # many exactly coplanar / collinear points
        X = rng.integers(-3, 4, size=(m, D)) * rng.choice([0.1, 0.37, 1 / 3])
    elif kind == "box_faces":  # large facets carrying many points
        X = rng.uniform(-1, 1, size=(m, D))
        X[np.arange(m), rng.integers(0, D, m)] = np.sign(rng.normal(size=m))
        X = X * rng.uniform(0.5, 2, D) + rng.uniform(-0.3, 0.3, D)
    elif kind == "planes":  # points on a few planes
        X = []
        for _ in range(int(rng.integers(2, 6))):
            n = rng.normal(size=D)
            n /= np.linalg.norm(n)
            P = rng.normal(size=(m // 2 + 1, D))
            X.append(P - np.outer(P @ n - rng.uniform(0.2, 1), n))
        X = np.concatenate(X)[:m]
    elif kind == "flat":  # flat, or thin around the flatness threshold
        X = rng.normal(size=(m, D))
        n = rng.normal(size=D)
        n /= np.linalg.norm(n)
        X -= np.outer(X @ n, n)
        thick = rng.choice([0, 1e-9, 1e-7, 3e-7, 1e-6, 1e-5]) * np.abs(X).max()
        X += thick * rng.normal(size=(m, D))
    elif kind == "sphere":  # every point a vertex
        X = rng.normal(size=(m, D))
        X = X / np.linalg.norm(X, axis=1)[:, None] + rng.normal(scale=0.3, size=D)
    elif kind == "near_boundary":  # origin on, just inside or just outside a facet
        X = rng.uniform(-1, 1, size=(m, D))
        X[:, 0] = np.where(rng.random(m) < 0.5, 1.0, -1.0) * rng.uniform(0, 1, m)
        X[:, 0] += 1.0 - rng.choice([0, 1e-7, 1.0001e-7, 0.9999e-7, 1e-12, -1e-12, 1e-3])
    else:  # "rounded": few significant digits, many ties
        X = np.round(rng.normal(size=(m, D)), int(rng.integers(1, 3)))
    X = np.asarray(X, float) * rng.choice([1e-3, 1.0, 7.0, 30.0])
    if rng.random() < 0.2:
        X[rng.random(len(X)) < 0.1] = np.nan
    return X


KINDS = ["gauss", "duplicates", "zeros", "lattice", "box_faces", "planes", "flat", "sphere",
         "near_boundary", "rounded"]


@pytest.mark.parametrize("D", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_radius_fast_equals_ball_radius(kind, D):
    rng = np.random.default_rng(10 * KINDS.index(kind) + D)
    fast = nonzero = 0
    for _ in range(150):
        X = point_set(rng, kind, D)
        ref = ball_radius(X)
        assert abs(radius_fast(X) - ref) <= 1e-12
        Y = np.ascontiguousarray(X[~np.isnan(X).any(axis=1)])
        fast += not pose_radius(Y, len(Y), D, REL_TOL, np.empty_like(Y), hull_work(max(len(Y), 1)))[0]
        nonzero += ref > 0
    if kind != "flat":  # flat-ish sets are decided by numpy's eigenvalue by design
        assert fast >= 140  # the numba path itself decides almost everything
    if kind not in ("near_boundary", "flat"):
        assert nonzero >= 100


def test_radius_fast_known_sets():
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    assert radius_fast(cube) == pytest.approx(1.0, abs=1e-12)
    assert radius_fast(np.vstack([cube, cube, np.zeros((5, 3))])) == pytest.approx(1.0, abs=1e-12)
    octa = np.vstack([np.eye(3), -np.eye(3)])
    assert radius_fast(octa) == pytest.approx(1 / math.sqrt(3), abs=1e-12)
    assert radius_fast(cube + [1.0, 0, 0]) == 0.0  # origin on a facet
    assert radius_fast(cube + [2.0, 0, 0]) == 0.0
    assert radius_fast(np.c_[cube[:, :2], np.zeros(8)]) == 0.0  # flat
    assert radius_fast(np.full((4, 3), np.nan)) == 0.0
    square = np.array([[1.0, 1], [1, -1], [-1, 1], [-1, -1], [0, 0], [1, 1]])
    assert radius_fast(square) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("D", [2, 3])
def test_radius_fast_at_the_thresholds(D):
    """Inradius right at ball_radius's rel_tol·scale threshold, and thickness right at its
    flatness threshold: the decisions must be ball_radius's own (ties included)."""
    box = np.array(np.meshgrid(*[[-1.0, 1.0]] * D, indexing="ij")).reshape(D, -1).T
    box = np.vstack([box, 0.3 * box])
    seen = set()
    for f in (1 - 1e-6, 1 - 1e-9, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 1e-9, 1 + 1e-6):
        for s in (0.5, 1.0, 13.0):
            delta = 2 * s * REL_TOL * f / (1 + REL_TOL * f)  # inradius = f·rel_tol·scale
            X = box * s
            X[:, 0] += s - delta
            ref = ball_radius(X)
            assert radius_fast(X) == ref
            seen.add(ref > 0)
    rng = np.random.default_rng(7)
    for f in (1 - 1e-6, 1 - 1e-9, 1.0, 1 + 1e-9, 1 + 1e-6, 1.01):
        X = rng.uniform(-1, 1, (200, D))
        X[:, -1] *= 1e-6
        for _ in range(3):  # scale the thin axis until σ_min = f · the flatness threshold
            c = X - X.mean(axis=0)
            smin = np.sqrt(np.linalg.eigvalsh(c.T @ c)[0])
            X[:, -1] *= f * REL_TOL * np.abs(X).max() * np.sqrt(len(X)) / smin
        ref = ball_radius(X)
        assert abs(radius_fast(X) - ref) <= 1e-12
        seen.add(("flat", ref > 0))
    assert seen == {True, False, ("flat", True), ("flat", False)}  # both sides were hit
