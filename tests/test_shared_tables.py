"""Tables shared across palm widths and mirror fingers give the per-design results."""
import math

import numpy as np
import pytest

from handopt.evaluate import _scores, evaluate_serial_group, field_for
from handopt.hands.serial import Constants, SerialDesign
from handopt.model.grids import Resolution, pose_grid, sample_commands
from handopt.model.hand import finger_model
from handopt.model.shared import mirror_angle, shared_hand_fields
from handopt.objects import BUILTIN_IDS, builtin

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
        for m in ("manipulability", "manipulability_free", "cageable_fraction", "feasible_fraction", "max_radius"):
            assert g[m] == pytest.approx(single[m], abs=1e-9), m


@pytest.mark.parametrize("obj", ["T3", "T7", "T10"])
def test_bisect_all_mode_gives_the_same_table(obj):
    from handopt.model.freeset import finger_energy_table
    from handopt.model.geometry import pack_shape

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


def test_group_rows_equal_design_rows(tmp_path):
    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import evaluate_group_rows, evaluate_rows, finger_groups, resolve_objects, settings_from_config
    from pathlib import Path

    cfg = load_config(Path(__file__).parent / "data" / "tiny.yaml")
    st = settings_from_config(cfg)
    objects = list(resolve_objects(cfg).items())
    groups = finger_groups(sample_designs(cfg))
    assert sorted(map(len, groups)) == [2, 2, 2]  # three finger geometries x two palms
    for g in groups:
        grouped = evaluate_group_rows(g, objects, st)
        single = [r for d in g for r in evaluate_rows(d, objects, st)]
        key = lambda r: (r["design_id"], r["object"])
        for a, b in zip(sorted(grouped, key=key), sorted(single, key=key)):
            assert key(a) == key(b) and a["error"] == b["error"] == ""
            for m in ("manipulability", "manipulability_free", "manipulability_caged", "cageable_fraction",
                      "feasible_fraction", "max_radius"):
                assert a[m] == pytest.approx(b[m], abs=1e-9), m
