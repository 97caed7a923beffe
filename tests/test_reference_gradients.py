"""Serial revision 2's per-finger gradients and Minkowski wrench sets (docs/model.md §4, §6, §9).

The reference's envelope-theorem gradients against central differences of its own
energies, its tie and symmetry rules, and its radii; then the fast kernels
(``handopt.families.serial.gradients`` and ``.minkowski``) against the reference, skipped
until those modules import.
"""
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from handopt.config import Box, Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.objects import builtin
from handopt.testing.reference import ReferenceGeometry, _Finger, _mirror_shape, reference_evaluate
from handopt.testing.reference_gradients import (
    _ball_radius,
    _derivative,
    finger_wrenches,
    reference_finger_gradients,
    reference_minkowski_radius,
)

C = Constants()
ITERS = 45  # bisection steps: boundary points to ~1e-14 rad, far below the FD's resolution
H_POS, H_ANG = 1e-4, math.radians(0.01)


def random_design(topo, rng, n):
    """A design of the agreement tests' ranges that has an admissible configuration."""
    k = len(topo)
    while True:
        d = SerialDesign(topo, float(rng.choice([0.04, 0.08, 0.12])), tuple(rng.uniform(0.02, 0.06, k)),
                         tuple(np.r_[rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5, k - 1)]))
        if _Finger(d, C, n).open is not None:
            return d


class OneFinger:
    """One finger of a design facing one object, energies at world poses for every node."""

    def __init__(self, design, shape, n, right):
        self.design, self.shape, self.right = design, shape, right
        self.fing = _Finger(design, C, n)
        self.geom = ReferenceGeometry(_mirror_shape(shape) if right else shape)
        self.nodes = range(n ** len(design.topology))

    def frame(self, q):
        # docs/model.md §3, restated here rather than taken from the module under test
        x, y, th = q
        return (self.design.palm / 2 - x, y, -th) if self.right else (x + self.design.palm / 2, y, th)

    def energies(self, q, sources=False):
        out = self.fing.energies(self.geom, self.frame(q), self.nodes, ITERS, return_sources=True)
        if not out[1]:
            return None
        return (np.array(out[0]), out[2]) if sources else np.array(out[0])

    def gradients(self, q):
        return reference_finger_gradients(self.design, self.shape, C, Resolution(joint_samples=self.fing.n),
                                          q, self.right, iters=ITERS)

    def touching_poses(self, rng, count, tries=400):
        """Feasible world poses where some command settles against the object."""
        out = []
        for _ in range(tries):
            u = rng.uniform(-0.04, 0.12)  # across the finger's reach, from its base
            x = self.design.palm / 2 - u if self.right else u - self.design.palm / 2
            q = (x, rng.uniform(0.02, 0.13), 0.0 if self.shape.symmetry_order == 0 else rng.uniform(0, 2 * math.pi))
            got = self.energies(q, sources=True)
            if got is not None and any(s.kind == "boundary" for s in got[1]):
                out.append(q)
                if len(out) == count:
                    break
        return out


def fd_gradients(f: OneFinger, q):
    """Central differences (N, 3) of the energies at world pose q, and per node whether
    second-order one-sided differences from the two sides agree to 1e-3 (no kink within
    two steps: they share their h² error, so only a kink parts them). None when a pose of
    the stencil is infeasible.

    The differences at h (0.1 mm, 0.01°) and 2h combine (Richardson) to cancel their h²
    error: where b(q) curves on a 2.5 mm scale the plain one at 0.1 mm is 3e-4 off.
    """
    circle = f.shape.symmetry_order == 0
    E0 = f.energies(q)
    cen = np.zeros((len(E0), 3))
    smooth = np.ones(len(E0), bool)
    for m, h in enumerate((H_POS, H_POS, None if circle else H_ANG)):
        if h is None:
            continue
        Es = {}
        for s in (-2, -1, 1, 2):
            Es[s] = f.energies(tuple(v + (s * h if i == m else 0.0) for i, v in enumerate(q)))
            if Es[s] is None:
                return None
        cen[:, m] = (8 * (Es[1] - Es[-1]) - (Es[2] - Es[-2])) / (12 * h)
        fwd = (-3 * E0 + 4 * Es[1] - Es[2]) / (2 * h)
        bwd = (3 * E0 - 4 * Es[-1] + Es[-2]) / (2 * h)
        smooth &= np.abs(fwd - bwd) <= 1e-3 * np.maximum(np.abs(fwd), np.abs(bwd)) + 1e-8
    return cen, smooth


# (topology, object, right finger, seed, joint samples): each object kind, both fingers
FD_CASES = [
    ("R", "T3", False, 0, 5), ("P", "T3", True, 1, 5), ("RR", "T3", False, 2, 4), ("RRR", "T3", True, 3, 3),
    ("RP", "T7", False, 4, 3), ("P", "T7", True, 5, 4),
    ("PR", "T9", False, 6, 4), ("RR", "T9", True, 7, 4), ("RRR", "T9", False, 8, 3),
    ("R", "T1", True, 9, 5), ("RP", "T1", False, 10, 4), ("PRR", "T1", True, 11, 3),
]


@pytest.mark.parametrize("topo,obj,right,seed,n", FD_CASES)
def test_reference_gradients_match_central_differences_of_its_energies(topo, obj, right, seed, n):
    rng = np.random.default_rng(seed)
    f = OneFinger(random_design(topo, rng, n), builtin(obj), n, right)
    poses = f.touching_poses(rng, 2)
    assert len(poses) == 2
    compared = 0
    for q in poses:
        G = f.gradients(q)
        fd = fd_gradients(f, q)
        assert G is not None and fd is not None
        cen, smooth = fd
        if f.shape.symmetry_order == 0:
            assert (G[:, 2] == 0).all()  # a circle has no torque axis
        err = np.abs(G - cen).max(axis=1)
        tol = 1e-4 * np.abs(cen).max(axis=1) + 1e-8
        assert (err[smooth] <= tol[smooth]).all(), (q, err[smooth].max())
        compared += int((smooth & (np.abs(cen).max(axis=1) > 1e-3)).sum())
    assert compared >= 1  # a touching row away from kinks was checked


def test_zero_gradient_where_no_settled_configuration_touches():
    rng = np.random.default_rng(20)
    shape = builtin("T9")
    for topo in ("RR", "PRR"):
        design = random_design(topo, rng, 4)
        for right in (False, True):
            f = OneFinger(design, shape, 4, right)
            far = (0.0, 0.5, 0.3)  # out of every finger's reach (links ≤ 60 mm + 40 mm stroke)
            _, srcs = f.energies(far, sources=True)
            assert all(s.kind == "free" for s in srcs)
            assert (f.gradients(far) == 0).all()
            # at touching poses, exactly the commands that settle on a free node are zero
            for q in f.touching_poses(rng, 2):
                _, srcs = f.energies(q, sources=True)
                free = np.array([s.kind == "free" for s in srcs])
                G = f.gradients(q)
                assert (G[free] == 0).all()
                assert (np.abs(G[~free]).max(axis=1) > 0).all()


def test_sources_follow_the_tie_order():
    rng = np.random.default_rng(21)
    f = OneFinger(random_design("RRR", rng, 4), builtin("T3"), 4, False)
    q = f.touching_poses(rng, 1)[0]
    srcs = f.fing.sources(f.geom, f.frame(q), ITERS)
    kinds = [s.kind for s in srcs]
    nfree = kinds.count("free")
    assert kinds == ["free"] * nfree + ["boundary"] * (len(srcs) - nfree)
    assert [s.index for s in srcs] == list(range(len(srcs)))
    assert [s.node for s in srcs[:nfree]] == sorted(s.node for s in srcs[:nfree])
    keys = [(s.node, s.axis, s.dirn) for s in srcs[nfree:]]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    _, arg = f.energies(q, sources=True)
    for node, s in zip(f.nodes, arg):
        cmd = f.fing.config(np.unravel_index(node, (4,) * 3))
        u = [sum(w * abs(a - b) for w, a, b in zip(f.fing.w, t.config, cmd)) for t in srcs]
        assert u[s.index] <= min(u) + 1e-12 and all(v > min(u) + 1e-12 for v in u[:s.index])


def test_mirror_symmetry_on_the_square():
    rng = np.random.default_rng(22)
    shape = builtin("T3")  # mirror-symmetric about its y-axis
    checked = 0
    for topo in ("RR", "RP", "RRR"):
        design = random_design(topo, rng, 4)
        left = OneFinger(design, shape, 4, False)
        for x, y, th in left.touching_poses(rng, 2):
            GL = left.gradients((x, y, th))
            GR = reference_finger_gradients(design, shape, C, Resolution(joint_samples=4), (-x, y, -th), True,
                                            iters=ITERS)
            mirrored = GL * [-1.0, 1.0, -1.0]
            assert np.abs(GR - mirrored).max() <= 1e-9 * max(1.0, np.abs(GL).max())
            checked += int(np.abs(GL).max() > 0)
    assert checked >= 3


def test_derivative_steps_past_a_witness_change():
    # g C¹ but not C² 0.3 µm from the point (an edge's interior giving way to its
    # vertex, curvature 1/5 mm): a plain central difference at 1e-6 is off by 2.5e-5
    kink = lambda x: x + 100.0 * max(x - 3e-7, 0.0) ** 2
    assert abs((kink(1e-6) - kink(-1e-6)) / 2e-6 - 1.0) > 1e-5
    assert abs(_derivative(kink) - 1.0) <= 1e-12
    rho = 0.005  # the tightest smooth clearance: a circle of radius r_link
    smooth = lambda x: math.hypot(rho, x + 0.003)
    assert abs(_derivative(smooth) - 0.003 / math.hypot(rho, 0.003)) <= 1e-9


def test_ellipse_distance_matches_a_fine_inscribed_polygon():
    geom = ReferenceGeometry(builtin("T7"))
    a, b = geom.ellipses[0][2:4]
    t = np.linspace(0, 2 * np.pi, 400_000, endpoint=False)
    # an inscribed polygon: its distance exceeds the ellipse's by at most a·(π/n)²/2 ≈ 1.1e-12
    poly = Polygon(np.c_[a * np.cos(t), b * np.sin(t)])
    rng = np.random.default_rng(23)
    n = 0
    for _ in range(60):
        p0 = rng.uniform(-0.08, 0.08, 2)
        ang = rng.uniform(0, 2 * np.pi)
        p1 = p0 + rng.uniform(0.01, 0.06) * np.array([math.cos(ang), math.sin(ang)])
        d = geom.distance(tuple(p0), tuple(p1))
        if d == 0.0:
            continue
        n += 1
        dp = LineString([p0, p1]).distance(poly)
        assert -1.2e-12 <= d - dp <= 1e-16
    assert n >= 30


def test_minkowski_radius_of_known_sets():
    # (±1, 0) ⊕ (0, ±2): the rectangle [−1, 1] × [−2, 2]
    assert reference_minkowski_radius([[1, 0], [-1, 0]], [[0, 2], [0, -2]]) == pytest.approx(1.0, abs=1e-9)
    cube = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T.astype(float)
    # the cube ⊕ {0, 0.5 e_x}: the box [−1, 1.5] × [−1, 1]²
    assert reference_minkowski_radius(cube, [[0, 0, 0], [0.5, 0, 0]]) == pytest.approx(1.0, abs=1e-9)
    assert reference_minkowski_radius(cube, [[2.0, 0, 0]]) == 0.0  # origin outside
    assert reference_minkowski_radius(cube[:, :2], np.zeros((0, 2))) == 0.0
    # duplicates and NaN rows do not change the set
    assert reference_minkowski_radius(np.vstack([cube, cube, np.full((1, 3), np.nan)]), [[0, 0, 0]]) == \
        pytest.approx(1.0, abs=1e-9)


def test_reference_evaluate_wrench_sets_are_its_gradients():
    design = random_design("RRR", np.random.default_rng(34), 3)
    shape = builtin("T3")
    res = Resolution(joint_samples=3, pose_step=0.03, angle_step=math.radians(45), commands=12,
                     pose_box=Box(x=(-0.1203, 0.1197), y=(-0.0393, 0.2007)),
                     test_box=Box(x=(-0.03, 0.03), y=(0.02, 0.11)), boundary_iterations=40)
    ref = reference_evaluate(design, shape, res, C, seed=3, design_id="grad")
    cmds = ref["commands"]
    feas = ref["test_feasible"]
    assert feas.sum() >= 4 and (ref["radius"] > 0).sum() >= 4 and ref["manipulability"] > 0
    for p in np.flatnonzero(feas):
        WL = finger_wrenches(ref["grad_left"][p], shape.L, False)
        WR = finger_wrenches(ref["grad_right"][p], shape.L, False)
        assert ref["radius"][p] == reference_minkowski_radius(WL, WR)
        assert np.array_equal(ref["W_test"][:, p], WL[cmds[:, 0]] + WR[cmds[:, 1]])
        sampled = _ball_radius(ref["W_test"][:, p])
        assert ref["radius_caged"][p] <= sampled + 1e-12 <= ref["radius"][p] + 2e-12  # nested sets
    assert np.isnan(ref["W_test"][:, ~feas]).all()
    held = np.where(ref["cageable"], ref["radius"], 0.0)
    assert ref["manipulability"] == pytest.approx(held.mean(), abs=1e-15)
    assert ref["manipulability_free"] == pytest.approx(ref["radius"].mean(), abs=1e-15)


# ---------------------------------------------------------------- fast vs reference
# (topology, object, seed, joint samples): the fast kernels at 4–5 samples per joint
FAST_CASES = [("R", "T3", 30, 5), ("PR", "T3", 31, 5), ("RRR", "T3", 32, 4), ("RP", "T7", 33, 4),
              ("RR", "T9", 34, 5), ("RPR", "T9", 35, 4), ("P", "T1", 36, 5), ("RRP", "T1", 37, 4)]


def _hand_poses(design, shape, n, rng):
    """World poses for both fingers: touching either finger, between them, out of reach
    and on the palm (infeasible)."""
    poses = []
    for right in (False, True):
        poses += OneFinger(design, shape, n, right).touching_poses(rng, 2)
    for _ in range(3):
        poses.append((rng.uniform(-0.015, 0.015), rng.uniform(0.035, 0.09), rng.uniform(0, 2 * math.pi)))
    poses += [(0.0, 0.5, 0.2), (0.0, 0.0, 0.0)]
    if shape.symmetry_order == 0:
        poses = [(x, y, 0.0) for x, y, _ in poses]
    return np.array(poses)


@pytest.mark.parametrize("topo,obj,seed,n", FAST_CASES)
def test_fast_finger_gradients_match_reference(topo, obj, seed, n):
    finger_gradients = pytest.importorskip("handopt.families.serial.gradients").finger_gradients
    from handopt.families.serial.fields import finger_model

    rng = np.random.default_rng(seed)
    design, shape = random_design(topo, rng, n), builtin(obj)
    fm = finger_model(design, C, n)
    poses = _hand_poses(design, shape, n, rng)
    N = n ** len(topo)
    some = np.array(sorted(rng.choice(N, size=min(N, 7), replace=False)), dtype=np.int64)
    touching = 0
    for right in (False, True):
        fg = finger_gradients(fm, shape, poses, C, 40, right)
        sub = finger_gradients(fm, shape, poses, C, 40, right, cmd_nodes=some)
        assert fg.offsets.shape == (len(poses) + 1,) and fg.offsets[0] == 0 and fg.offsets[-1] == len(fg.grads)
        assert (np.diff(fg.offsets) >= 0).all() and fg.node_grad.shape == (len(poses), N)
        assert sub.node_grad.shape == (len(poses), len(some))
        for p, q in enumerate(poses):
            ref = reference_finger_gradients(design, shape, C, Resolution(joint_samples=n), q, right, iters=40)
            assert bool(fg.feasible[p]) == (ref is not None) == bool(sub.feasible[p]), q
            if ref is None:
                assert (fg.node_grad[p] == -1).all() and (sub.node_grad[p] == -1).all()
                continue
            rows = fg.node_grad[p]
            assert (rows >= fg.offsets[p]).all() and (rows < fg.offsets[p + 1]).all()
            tol = np.maximum(1e-6 * np.abs(ref).max(axis=1), 1e-9)
            assert (np.abs(fg.grads[rows] - ref).max(axis=1) <= tol).all(), (right, q)
            assert (np.abs(sub.grads[sub.node_grad[p]] - ref[some]).max(axis=1) <= tol[some]).all(), (right, q)
            touching += int((np.abs(ref).max(axis=1) > 0).any())
    assert touching >= 4


# (topology, object, seed, joint samples): two or three joints, so that both fingers'
# sets span the wrench space at some poses between them and the radii are not all 0
# (the ellipse is left to the gradient tests: its reference distances cost 0.5 s a pose)
MINKOWSKI_CASES = [("RR", "T3", 40, 5), ("RRR", "T3", 41, 4), ("RRR", "T9", 41, 4), ("RPR", "T9", 41, 4),
                   ("RRP", "T1", 41, 4), ("RR", "T1", 40, 5)]


@pytest.mark.parametrize("topo,obj,seed,n", MINKOWSKI_CASES)
def test_fast_minkowski_radius_matches_reference(topo, obj, seed, n):
    finger_gradients = pytest.importorskip("handopt.families.serial.gradients").finger_gradients
    minkowski_radius = pytest.importorskip("handopt.families.serial.minkowski").minkowski_radius
    from handopt.families.serial.fields import finger_model

    rng = np.random.default_rng(seed)
    design, shape = random_design(topo, rng, n), builtin(obj)
    two_d = shape.symmetry_order == 0
    poses = [(rng.uniform(-0.015, 0.015), rng.uniform(0.035, 0.09), 0.0 if two_d else rng.uniform(0, 2 * math.pi))
             for _ in range(6)]  # between the fingers
    poses += [OneFinger(design, shape, n, right).touching_poses(rng, 1)[0] for right in (False, True)]
    fm = finger_model(design, C, n)
    fgs = [finger_gradients(fm, shape, np.array(poses), C, 40, right) for right in (False, True)]
    res = Resolution(joint_samples=n)
    positive = 0
    for p, q in enumerate(poses):
        refs = [reference_finger_gradients(design, shape, C, res, q, right, iters=40) for right in (False, True)]
        if refs[0] is None or refs[1] is None:
            continue
        fast = [finger_wrenches(fg.grads[fg.offsets[p]:fg.offsets[p + 1]], shape.L, two_d) for fg in fgs]
        rf = minkowski_radius(*fast)
        rr = reference_minkowski_radius(*(finger_wrenches(g, shape.L, two_d) for g in refs))
        gap = max(np.abs(fg.grads[fg.node_grad[p]] - g).max() for fg, g in zip(fgs, refs))
        assert abs(rf - rr) <= (1e-9 if gap <= 1e-10 else 1e-6 * rr + 1e-12), (q, rf, rr, gap)
        positive += int(rr > 0)
    assert positive >= 2
