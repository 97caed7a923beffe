"""Serial revision 2's exact wrenches (docs/model.md §4, §6): the kernel's gradients against
small-step central differences of its own energies, the mirror symmetry of the wrench
sets and radii, and inspect at orientations outside the grid's first period."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from handopt.cli import main
from handopt.config import Constants
from handopt.families.serial.design import design_from_params
from handopt.families.serial.fields import finger_model, finger_tables
from handopt.families.serial.gradients import finger_gradients, wrenches
from handopt.families.serial.minkowski import minkowski_radius
from handopt.objects import builtin

C = Constants()
ITERS = 45  # energies to ~1e-15 J, so the differences below resolve 1e-4 of a gradient
STEP = (1e-4, 1e-4, math.radians(0.01))  # m, m, rad


def random_design(rng, topo):
    params = {"palm": float(rng.choice([0.04, 0.08, 0.12]))}
    for j in range(len(topo)):
        params[f"d_{j + 1}"] = rng.uniform(0.02, 0.06)
        params[f"phi_{j + 1}"] = rng.uniform(-0.8, 0.8) if j == 0 else rng.uniform(-1.5, 1.5)
    return design_from_params(topo, params)


def fd_gradient(fm, shape, pose, right):
    """(N, 3) central differences of every node's energy with the steps STEP, improved by
    the differences at twice the step (Richardson: a 5 mm curvature radius leaves a plain
    0.1 mm difference up to ~1e-4 off), and per node whether the two differences agree
    to 1e-4 (no kink within the steps: a source that takes over there changes the slope)."""
    nodes = np.arange(fm.grid.n_nodes)
    g = np.zeros((len(nodes), 3))
    smooth = np.ones(len(nodes), bool)
    for a in range(3):
        q = np.repeat(np.asarray(pose, float)[None], 4, axis=0)
        for r, k in enumerate((-2, -1, 1, 2)):
            q[r, a] += k * STEP[a]
        E, feas = finger_tables(fm, shape, q, nodes, C, ITERS, right)
        if not feas.all():
            return None, None
        d1 = (E[2] - E[1]) / (2 * STEP[a])
        d2 = (E[3] - E[0]) / (4 * STEP[a])
        g[:, a] = (4 * d1 - d2) / 3
        smooth &= np.abs(d1 - d2) <= 1e-4 * np.maximum(np.abs(d1), 1e-3)
    return g, smooth


@pytest.mark.parametrize("topo,oid", [("R", "T1"), ("P", "T3"), ("RR", "T9"), ("RP", "T7"), ("PR", "T5"),
                                      ("RRP", "T10"), ("RRR", "T3"), ("PRR", "T8"), ("RPR", "T6")])
def test_gradients_match_small_step_differences(topo, oid):
    rng = np.random.default_rng(sum(map(ord, topo + oid)))
    shape = builtin(oid)
    compared = 0
    for _ in range(6):
        d = random_design(rng, topo)
        fm = finger_model(d, C, 5)
        if not fm.valid:
            continue
        right = bool(rng.integers(2))
        # around the finger's base (the left one's is at x = −palm/2), where it can touch
        base = d.palm / 2 * (1 if right else -1)
        n = 40 if len(topo) == 1 else 12
        poses = np.column_stack([base + rng.uniform(-0.05, 0.05, n), rng.uniform(0.0, 0.1, n), rng.uniform(-1, 1, n)])
        fg = finger_gradients(fm, shape, poses, C, ITERS, right)
        for p in np.flatnonzero(fg.feasible):
            fd, smooth = fd_gradient(fm, shape, poses[p], right)
            if fd is None:
                continue
            G = fg.grads[fg.node_grad[p]]
            scale = np.maximum(np.abs(fd).max(axis=1), 1e-3)
            err = np.abs(G - fd).max(axis=1) / scale
            assert (err[smooth] <= 1e-4).all(), (d, poses[p], err[smooth].max())
            compared += int((smooth & (np.abs(fd).max(axis=1) > 1e-3)).sum())
    assert compared >= 10  # touching nodes were compared, not only zeros


@pytest.mark.parametrize("oid", ["T3", "T4", "T5", "T6", "T8", "T10", "T1"])
def test_mirror_pose_has_the_mirror_wrench_set(oid):
    """For an object symmetric under x → −x in its own frame (every built-in but the L) the
    hand's wrench set at (−x, y, −θ) is the mirror image (fx → −fx, τ → −τ) of the one at
    (x, y, θ): the fingers swap roles. So are the radii, to 1e-9."""
    shape = builtin(oid)
    two_d = shape.symmetry_order == 0
    rng = np.random.default_rng(7)
    flip = np.array([-1.0, 1.0] if two_d else [-1.0, 1.0, -1.0])
    checked = 0
    for topo in ("RR", "RRR", "PRP"):
        d = random_design(rng, topo)
        fm = finger_model(d, C, 6)
        if not fm.valid:
            continue
        q = np.column_stack([rng.uniform(-0.06, 0.06, 8), rng.uniform(0.01, 0.1, 8), rng.uniform(-1.5, 1.5, 8)])
        m = q * [-1.0, 1.0, -1.0]
        sets = {}
        for name, poses in (("q", q), ("m", m)):
            sets[name] = [finger_gradients(fm, shape, poses, C, 30, r) for r in (False, True)]
        for p in range(len(q)):
            (lq, rq), (lm, rm) = ([g.feasible[p] for g in sets[n]] for n in ("q", "m"))
            assert lq == rm and rq == lm  # the left finger at q is the right one at the mirror pose
            if not (lq and rq):
                continue
            W = {n: [wrenches(g.at(p), float(shape.L), two_d) for g in sets[n]] for n in sets}
            # the left set at q mirrors the right set at the mirror pose, as convex sets (equal
            # support functions): sources of exactly mirrored energies may tie either way
            U = rng.normal(size=(64, len(flip)))
            for side in (0, 1):
                a = (W["q"][side] * flip) @ U.T
                b = W["m"][1 - side] @ U.T
                assert np.abs(a.max(axis=0) - b.max(axis=0)).max() <= 1e-8 * max(1.0, np.abs(a).max())
            r_q, r_m = minkowski_radius(*W["q"]), minkowski_radius(*W["m"])
            assert abs(r_q - r_m) <= 1e-9
            checked += int(r_q > 0)
    assert checked >= 1 or oid in ("T1",)


RR = json.dumps({"topology": "RR", "palm": 0.06, "d": [0.05, 0.045], "phi": [-0.2, 0.4]})
RRR = json.dumps({"topology": "RRR", "palm": 0.08, "d": [0.045, 0.04, 0.035], "phi": [0.0, -0.3, -0.3]})
CMD = json.dumps({"left": [-0.6, -1.2], "right": [1.5707963267948966, 1.5707963267948966]})


TINY = Path(__file__).parent / "data" / "tiny.yaml"


def _inspect(design, oid, x, y, th, command, config=None):
    extra = ["--config", str(config)] if config else []
    r = CliRunner().invoke(main, ["inspect", "--design", design, "--object", oid, "--pose", str(x), str(y), str(th),
                                  "--command", command, *extra])
    assert r.exit_code == 0, r.output
    return json.loads(r.output)


def test_inspect_outside_the_first_period_is_the_same_orientation():
    """The issue's case: at θ = −15° the square's hand energy was the θ = 0 value (0.158231)
    though the fingers summed to 0.151259. Now −15°, 75° and 75° + 360° agree, and the
    energy is the fingers' sum."""
    outs = [_inspect(RR, "T3", -0.0213, 0.0587, th, CMD) for th in (-0.2617993877991494, 1.3089969389957472,
                                                                     1.3089969389957472 + 2 * math.pi)]
    for o in outs:  # (the grid node's orientation is θ mod the period: equal to rounding)
        assert o["energy"] == pytest.approx(o["fingers"]["left"]["energy"] + o["fingers"]["right"]["energy"],
                                            rel=1e-9)
    for key in ("energy", "escape_barrier", "radius"):
        assert outs[0][key] == pytest.approx(outs[1][key], rel=1e-9, abs=1e-12), key
        assert outs[2][key] == pytest.approx(outs[1][key], rel=1e-9, abs=1e-12), key
    assert outs[0]["wrench"] == pytest.approx(outs[1]["wrench"], rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("oid", ["T1", "T3", "T4", "T5", "T6", "T9"])
def test_inspect_energy_is_the_fingers_sum_at_any_orientation(oid):
    """For every symmetry order: negative angles and angles beyond the first period give the
    hand energy of the fingers at that pose (the cage status of the same orientation); a
    circle (order 0) is the same at every angle."""
    order = builtin(oid).symmetry_order
    period = 2 * math.pi / order if order else 2 * math.pi
    for th in (-0.3, -period + 0.2, period + 0.1, 2 * period - 0.05, -7.0):
        o = _inspect(RRR, oid, 0.01, 0.07, th, "closed", TINY)
        if not o["feasible"]:
            continue
        assert o["energy"] == pytest.approx(o["fingers"]["left"]["energy"] + o["fingers"]["right"]["energy"],
                                            rel=1e-9, abs=1e-12), th
        same = _inspect(RRR, oid, 0.01, 0.07, math.remainder(th, period) if order else 0.0, "closed", TINY)
        for key in ("energy", "escape_barrier", "caged", "radius"):
            assert o[key] == pytest.approx(same[key], rel=1e-9, abs=1e-12), (th, key)
