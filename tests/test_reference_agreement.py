"""Fast evaluator vs the slow reference evaluator on seeded random small cases (§9)."""
import math

import numpy as np
import pytest

from handopt.config import Box, Constants, Resolution
from handopt.families.serial.design import SERIAL_TOPOLOGIES, SerialDesign
from handopt.families.serial.evaluate import evaluate_serial, field_for
from handopt.families.serial.metrics import METRICS
from handopt.objects import BUILTIN_IDS, builtin
from handopt.testing.reference import reference_evaluate

C = Constants()


def random_case(seed):
    rng = np.random.default_rng(seed)
    topo = SERIAL_TOPOLOGIES[seed % 14]
    k = len(topo)
    design = SerialDesign(topo, float(rng.choice([0.04, 0.08, 0.12])),
                          tuple(rng.uniform(0.02, 0.06, k)),
                          tuple(np.r_[rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5, k - 1)]))
    # the ellipse's reference geometry is slow: give it the coarsest grid
    obj = builtin(BUILTIN_IDS[(seed * 7) % 10])
    step = 0.03 if obj.id != "T7" else 0.05
    res = Resolution(joint_samples=int(rng.integers(3, 6)) if k < 3 else 3, pose_step=step,
                     angle_step=math.radians(60), commands=16,
                     # boxes offset by odd amounts: exact touching (a floating-point tie
                     # between the two geometries) must not be what a case tests
                     pose_box=Box(x=(-0.1203, 0.1197), y=(-0.0493 if step == 0.05 else -0.0393, 0.2007)),
                     test_box=Box(x=(-0.06, 0.06), y=(0.01 if step == 0.03 else 0.0, 0.13 if step == 0.03 else 0.15)),
                     boundary_iterations=40)
    return design, obj, res


# seeds 0-19 cycle through the topologies and objects; most score 0, so six more that
# score (3-D wrench spaces on polygons, the non-convex L, a circle, and the two cases in
# 400 with a non-zero strict score) make the radius and score comparisons count
SEEDS = list(range(20)) + [24, 34, 63, 74, 151, 254]


@pytest.mark.parametrize("seed", SEEDS)
def test_fast_matches_reference(seed):
    design, obj, res = random_case(seed)
    ref = reference_evaluate(design, obj, res, C, seed=3, design_id=f"case{seed}")
    ev = field_for(design, obj, res, C, seed=3, design_id=f"case{seed}")
    assert (ev is None) == (not ref["valid"])
    if ev is None:
        return
    E, Er = ev.field.E, ref["E"]
    assert np.array_equal(ev.field.feasible, ref["feasible"])
    assert np.array_equal(np.isfinite(E), np.isfinite(Er))
    fin = np.isfinite(E)
    assert np.abs(E[fin] - Er[fin]).max(initial=0) <= 1e-9
    # wrenches of the sampled pairs at the test poses, and each finger's gradient at every
    # node: the reference's come from its own clearance differences (~1e-9 relative)
    g = ev.field.grid
    mask = np.broadcast_to(g.test[:, :, None], g.shape)
    W, Wr = ev.W[:, mask], ref["W_test"]
    assert np.array_equal(np.isnan(W), np.isnan(Wr))
    ok = ~np.isnan(W)
    assert np.abs(W[ok] - Wr[ok]).max(initial=0) <= 1e-7 * max(1.0, np.abs(Wr[ok]).max(initial=0))
    assert np.array_equal(ev.caged, ref["caged"])
    fast = evaluate_serial(design, obj, res, C, seed=3, design_id=f"case{seed}")
    for m in METRICS:
        assert fast[m] == pytest.approx(ref[m], rel=1e-7, abs=1e-9), m


def test_random_cases_are_not_trivial():
    """The agreement cases must exercise contact, caging and non-zero radii of every score."""
    valid = touched = caged = 0
    scored = {m: 0 for m in ("manipulability", "manipulability_free", "manipulability_caged")}
    for seed in SEEDS:
        design, obj, res = random_case(seed)
        ev = field_for(design, obj, res, C, seed=3, design_id=f"case{seed}")
        if ev is None:
            continue
        valid += 1
        E = ev.field.E[:, ev.field.feasible]
        touched += int((np.ptp(E, axis=1) > 0).any())
        caged += int(ev.caged.any())
        fast = evaluate_serial(design, obj, res, C, seed=3, design_id=f"case{seed}")
        for m in scored:
            scored[m] += int(fast[m] > 0)
    assert valid >= 20 and touched >= 20 and caged >= 10
    assert scored["manipulability"] >= 6 and scored["manipulability_free"] >= 6
    assert scored["manipulability_caged"] >= 1


def test_reference_scores_bisection_only_boundary_points():
    """With ``boundary_iterations`` at the isolation steps alone (``handopt optimize``'s
    level 0) a boundary point lies up to 1/32 of a cell short of contact, where the nearest
    point of the moving links can be one the edge's joint does not move (seed 24, PRR on
    the L): the reference gives that source the model's zero wrench instead of dividing by
    a zero derivative, and its energies and feasibility still agree with the fast
    evaluator's. Its wrenches are not compared: such points are dyadic fractions of a cell,
    so sources tie exactly, and the two evaluators order tied sources differently."""
    from handopt.families.serial.kernels.boundary import ISOLATION_STEPS

    design, obj, res = random_case(24)
    res = res.model_copy(update={"boundary_iterations": ISOLATION_STEPS})
    ref = reference_evaluate(design, obj, res, C, seed=3, design_id="case24")
    ev = field_for(design, obj, res, C, seed=3, design_id="case24")
    assert np.array_equal(ev.field.feasible, ref["feasible"])
    fin = np.isfinite(ev.field.E)
    assert np.array_equal(fin, np.isfinite(ref["E"]))
    assert np.abs(ev.field.E[fin] - ref["E"][fin]).max() <= 1e-9
    W = ref["W_test"]
    assert np.isfinite(W[~np.isnan(W)]).all() and (np.abs(W[~np.isnan(W)]) > 0).any()
