"""Tables shared across palm widths and mirror fingers give the per-design results."""
import math

import numpy as np
import pytest

from handopt.config import Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.evaluate import evaluate_serial_group, field_for
from handopt.families.serial.fields import finger_model
from handopt.families.serial.grids import pose_grid, sample_commands
from handopt.families.serial.metrics import METRICS
from handopt.families.serial.tables import mirror_angle, shared_hand_fields
from handopt.objects import BUILTIN_IDS, builtin
from handopt.testing.slow_scores import slow_scores as _scores

C = Constants()
RES = Resolution(joint_samples=5, pose_step=0.02, angle_step=math.radians(30), commands=16)
PALMS = (0.04, 0.08, 0.12)


def test_builtins_are_mirror_symmetric_on_the_grid():
    for key in BUILTIN_IDS:
        s = builtin(key)
        g = pose_grid(Resolution(), s.symmetry_order)
        beta = mirror_angle(s, g.thetas, g.period)
        assert beta is not None, key
    g = pose_grid(Resolution(), 1)
    assert mirror_angle(builtin("T9"), g.thetas, g.period) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("topo,obj", [("RRR", "T9"), ("PRP", "T3"), ("RR", "T1"), ("RPR", "T7")])
def test_shared_fields_equal_per_design_fields(topo, obj):
    k = len(topo)
    designs = [SerialDesign(topo, p, (0.045, 0.04, 0.035)[:k], (0.1, -0.4, 0.3)[:k]) for p in PALMS]
    shape = builtin(obj)
    grid = pose_grid(RES, shape.symmetry_order)
    fms = [finger_model(d, C, RES.joint_samples) for d in designs]
    cmds = [sample_commands(fm.grid.is_prismatic, RES.joint_samples, RES.commands, 0.25, i) for i, fm in enumerate(fms)]
    shared = shared_hand_fields(fms, shape, grid, cmds, C, RES)
    for d, c, f in zip(designs, cmds, shared):
        ref = field_for(d, shape, RES, C, 0, "", grid=grid, commands=c).field
        assert np.array_equal(f.feasible, ref.feasible)
        fin = np.isfinite(ref.E)
        assert np.array_equal(np.isfinite(f.E), fin)
        assert np.abs(f.E[fin] - ref.E[fin]).max(initial=0) <= 1e-9
        assert (np.ptp(ref.E[:, ref.feasible], axis=1) > 0).any()  # the finger really touches


def test_group_metrics_equal_single_metrics():
    designs = [SerialDesign("RRP", p, (0.05, 0.04, 0.03), (0.2, -0.3, 0.0)) for p in PALMS]
    shape = builtin("T4")
    ids = [f"id{p}" for p in PALMS]
    group = evaluate_serial_group(designs, shape, RES, C, 5, ids)
    for d, i, g in zip(designs, ids, group):
        single = _scores(field_for(d, shape, RES, C, 5, i))  # the per-design path (hand_field)
        for m in METRICS:
            assert g[m] == pytest.approx(single[m], abs=1e-9), m


@pytest.mark.parametrize("obj", ["T3", "T7", "T10"])
def test_bisect_all_mode_gives_the_same_table(obj):
    from handopt.families.serial.energy_tables import finger_energy_table
    from handopt.families.serial.packing import pack_shape

    d = SerialDesign("RPR", 0.08, (0.045, 0.04, 0.035), (0.1, -0.4, 0.3))
    fm = finger_model(d, C, 6)
    shape = builtin(obj)
    poses = pose_grid(RES, shape.symmetry_order).poses()
    poses[:, 0] += d.palm / 2
    args = (np.array([0, 1, 0]), np.array(d.d), np.array(d.phi), np.stack(fm.grid.values), fm.grid.weights,
            fm.admissible, fm.open_idx, *pack_shape(shape), float(shape.L), C.r_link, d.palm, poses,
            np.arange(fm.grid.n_nodes), 30)
    E1, f1 = finger_energy_table(*args, False)
    E2, f2 = finger_energy_table(*args, True)
    assert np.array_equal(f1, f2)
    fin = np.isfinite(E1)
    assert np.array_equal(fin, np.isfinite(E2))
    assert np.abs(E1[fin] - E2[fin]).max() <= 1e-12
    assert (np.ptp(E1[f1], axis=0) > 0).any()


@pytest.mark.parametrize("obj", ["T9", "T7"])
def test_sets_computed_together_equal_each_set_alone(obj):
    """finger_energy_tables runs several admissible sets through one masked search (in
    chunks of LANES); each set's table must be the single-set table, bit for bit."""
    from handopt.families.serial.energy_tables import finger_energy_table
    from handopt.families.serial.kernels.freeset import LANES, finger_energy_tables
    from handopt.families.serial.packing import pack_shape

    k = 3
    designs = [SerialDesign("RRR", p, (0.045, 0.04, 0.035), (0.6, -0.9, 0.3)) for p in (0.02, 0.05, 0.08, 0.12)]
    fms = [finger_model(d, C, 6) for d in designs]
    assert len({fm.admissible.tobytes() for fm in fms}) >= 3  # the palm really removes nodes
    order = [i % len(fms) for i in range(LANES + 3)]  # more sets than one chunk holds
    shape = builtin(obj)
    poses = pose_grid(RES, shape.symmetry_order).poses()
    poses[:, 0] += 0.04
    rng = np.random.default_rng(2)
    cmds = [rng.choice(fms[0].grid.n_nodes, 40, replace=False) for _ in order]
    rowmap = np.where(rng.random((len(order), len(poses))) < 0.8, 0, -1)
    for g in range(len(order)):
        hit = rowmap[g] >= 0
        rowmap[g, hit] = np.arange(hit.sum())
    R = (rowmap >= 0).sum(axis=1)
    out_off = np.concatenate([[0], np.cumsum(R * 40)]).astype(np.int64)
    common = (np.zeros(k, np.int64), np.array(designs[0].d), np.array(designs[0].phi), np.stack(fms[0].grid.values),
              fms[0].grid.weights)
    E, feas = finger_energy_tables(*common, np.stack([fms[i].admissible for i in order]),
                                   np.array([fms[i].open_idx for i in order], dtype=np.int64), *pack_shape(shape),
                                   float(shape.L), C.r_link, -1.0, poses, rowmap,
                                   np.concatenate(cmds).astype(np.int64), np.arange(len(order) + 1) * 40, out_off,
                                   30, True)
    feas_off = np.concatenate([[0], np.cumsum(R)])
    touched = 0
    for g, i in enumerate(order):
        hit = rowmap[g] >= 0
        E1, f1 = finger_energy_table(*common, fms[i].admissible, fms[i].open_idx, *pack_shape(shape), float(shape.L),
                                     C.r_link, -1.0, poses[hit], cmds[g].astype(np.int64), 30, True)
        assert np.array_equal(feas[feas_off[g]:feas_off[g + 1]], f1)
        assert np.array_equal(E[out_off[g]:out_off[g + 1]].reshape(R[g], 40), E1)
        touched += (np.ptp(E1[f1], axis=0) > 0).any()
    assert touched == len(order)


@pytest.mark.parametrize("obj", ["T3", "T9"])
def test_gradient_sets_computed_together_equal_each_set_alone(obj):
    """finger_gradient_sets shares a pose's collisions, boundary points and gradients among
    several admissible sets; each set's rows must be the single-set ones, bit for bit, and
    its energies the energy table's (to rounding: another order of additions)."""
    from handopt.families.serial.energy_tables import finger_energy_table
    from handopt.families.serial.gradients import finger_frame_gradients
    from handopt.families.serial.kernels.gradients import finger_gradient_sets
    from handopt.families.serial.packing import pack_shape

    designs = [SerialDesign("RRR", p, (0.045, 0.04, 0.035), (0.6, -0.9, 0.3)) for p in (0.02, 0.05, 0.08, 0.12)]
    fms = [finger_model(d, C, 6) for d in designs]
    assert len({fm.admissible.tobytes() for fm in fms}) >= 3
    shape = builtin(obj)
    poses = pose_grid(RES, shape.symmetry_order).poses()[::3]
    poses[:, 0] += 0.04
    rng = np.random.default_rng(3)
    cmds = [np.sort(rng.choice(fms[0].grid.n_nodes, 30, replace=False)) for _ in fms]
    rowmap = np.where(rng.random((len(fms), len(poses))) < 0.7, 0, -1)
    for g in range(len(fms)):
        hit = rowmap[g] >= 0
        rowmap[g, hit] = np.arange(hit.sum())
    R = (rowmap >= 0).sum(axis=1)
    row_off = np.concatenate([[0], np.cumsum(R)])
    out_off = np.concatenate([[0], np.cumsum(R * 30)])
    common = (np.zeros(3, np.int64), np.array(designs[0].d), np.array(designs[0].phi),
              np.ascontiguousarray(np.stack(fms[0].grid.values)), fms[0].grid.weights)
    feas, off, grads, rows, energy = finger_gradient_sets(
        *common, np.stack([fm.admissible for fm in fms]), np.array([fm.open_idx for fm in fms], dtype=np.int64),
        *pack_shape(shape), float(shape.L), C.r_link, poses, rowmap, np.concatenate(cmds).astype(np.int64),
        np.arange(len(fms) + 1, dtype=np.int64) * 30, 30)
    touched = 0
    for g, fm in enumerate(fms):
        hit = rowmap[g] >= 0
        f1, off1, g1, rows1 = finger_frame_gradients(fm, pack_shape(shape), shape.L, C.r_link, poses[hit], cmds[g], 30)
        sl = slice(row_off[g], row_off[g + 1])
        assert np.array_equal(feas[sl], f1)
        for r in range(R[g]):
            a, b = off[row_off[g] + r], off[row_off[g] + r + 1]
            assert np.array_equal(grads[a:b], g1[off1[r]:off1[r + 1]])
            block = rows[out_off[g]:out_off[g + 1]].reshape(R[g], 30)[r]
            assert np.array_equal(block - a, np.where(rows1[r] >= 0, rows1[r] - off1[r], -1 - a)) or not f1[r]
        E1, _ = finger_energy_table(*common, fm.admissible, fm.open_idx, *pack_shape(shape), float(shape.L),
                                    C.r_link, -1.0, poses[hit], cmds[g].astype(np.int64), 30, True)
        Eg = energy[out_off[g]:out_off[g + 1]].reshape(R[g], 30)
        fin = np.isfinite(E1)
        assert np.array_equal(np.isfinite(Eg), fin) and np.abs(Eg[fin] - E1[fin]).max(initial=0) <= 1e-12
        touched += int((off1[1:] - off1[:-1] > 1).any())
    assert touched == len(fms)


def test_group_rows_equal_design_rows(tmp_path):
    from pathlib import Path

    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import evaluate_task, resolve_objects, settings_from_config, task_groups

    cfg = load_config(Path(__file__).parent / "data" / "tiny.yaml")
    st = settings_from_config(cfg)
    objects = list(resolve_objects(cfg).items())
    groups = task_groups(sample_designs(cfg))
    assert sorted(map(len, groups)) == [2, 2, 2]  # three finger geometries x two palms
    for g in groups:
        grouped = evaluate_task(g, objects, st)
        single = [r for d in g for r in evaluate_task([d], objects, st)]
        key = lambda r: (r["design_id"], r["object"])
        for a, b in zip(sorted(grouped, key=key), sorted(single, key=key)):
            assert key(a) == key(b) and a["error"] == b["error"] == ""
            for m in ("manipulability", "manipulability_free", "manipulability_caged", "cageable_fraction",
                      "feasible_fraction", "max_radius"):
                assert a[m] == pytest.approx(b[m], abs=1e-9), m


def test_grid_anchored_on_a_node_is_the_unanchored_grid():
    """inspect anchors the grid at the asked pose; on a node that must give the sweep's
    grid exactly (a one-ulp shift moves every boundary point within its tolerance)."""
    res = Resolution()
    base = pose_grid(res, 1)
    for q in [(-0.04, 0.1, 0.0), (0.07, 0.13, math.radians(45)), (-0.11, 0.03, math.radians(285)), (0.12, 0.22, 0.0)]:
        g = pose_grid(res, 1, anchor=q)  # as typed by a user: decimal metres, not the grid's own floats
        assert np.array_equal(g.xs, base.xs) and np.array_equal(g.ys, base.ys)
        assert np.array_equal(g.thetas, base.thetas)
    off = pose_grid(res, 1, anchor=(0.003, 0.0715, 0.1))
    assert np.min(np.abs(off.xs - 0.003)) < 1e-15 and np.min(np.abs(off.ys - 0.0715)) < 1e-15
    assert not np.array_equal(off.xs, base.xs) and np.min(np.abs(off.thetas - 0.1)) < 1e-15


def test_live_prefixes_mark_exactly_the_subtrees_with_a_reachable_node():
    # collision tests are skipped under a prefix that is not live, so a prefix wrongly
    # marked dead would drop real collisions from every table
    from handopt.families.serial.kernels.collide import _live_prefixes, _reachable
    from handopt.families.serial.kernels.gridgraph import _neighbours

    rng = np.random.default_rng(3)
    n, k = 4, 3
    N = n**k
    stride = np.array([n * n, n, 1], dtype=np.int64)
    nb = _neighbours(n, k, N, stride)
    idx = np.array(np.unravel_index(np.arange(N), (n,) * k)).T  # (N, k) joint indices
    adms = rng.random((2, N)) < 0.7
    adms[:, idx[:, 0] == 2] = False  # a wall: joint-1 index 3 is an island
    adms[:, idx[:, 0] == 3] = True
    opens = np.array([np.nonzero(adms[0])[0][0], np.nonzero(adms[1])[0][0]], dtype=np.int64)
    reach = _reachable(adms, opens, nb, N)
    want_reach = np.zeros(N, dtype=bool)
    for g in range(2):  # flood fill by repeated relaxation
        comp = np.zeros(N, dtype=bool)
        comp[opens[g]] = True
        for _ in range(N):
            grow = comp.copy()
            for i in np.nonzero(comp)[0]:
                for j in nb[i]:
                    if j >= 0 and adms[g, j]:
                        grow[j] = True
            if np.array_equal(grow, comp):
                break
            comp = grow
        want_reach |= comp
    assert np.array_equal(reach, want_reach)
    assert adms.any(axis=0).sum() > reach.sum() > 2  # an admissible island is left out
    live = _live_prefixes(reach, k, n, N, stride)
    for lev in range(k):
        width = n ** (lev + 1)
        want = np.zeros(width, dtype=bool)
        for i in np.nonzero(reach)[0]:
            want[np.ravel_multi_index(tuple(idx[i, :lev + 1]), (n,) * (lev + 1))] = True
        assert np.array_equal(live[lev, :width], want), lev
        assert not live[lev, width:].any()


def test_unique_rows_is_numpys_unique_of_rows():
    """The pose merging's (first, inverse) must be np.unique's along axis 0, order included
    (the tables' rows follow it), with duplicates, negatives and ties in leading columns."""
    from handopt.families.serial.tables import _unique_rows
    r = np.random.default_rng(4)
    for m in (0, 1, 7, 5000):
        keys = r.integers(-3, 4, size=(m, 3)).astype(np.int64) * np.array([10**9, 7, 1])
        first, inv = _unique_rows(keys)
        _, f0, i0 = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        np.testing.assert_array_equal(first, f0)
        np.testing.assert_array_equal(inv, i0.ravel())
