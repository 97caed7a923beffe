"""``handopt optimize`` and ``handopt refine`` on small configs (docs/model.md §12)."""
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from handopt.config import load_config_text
from handopt.families.registry import get
from handopt.families.serial.family import COARSE_BOUNDARY_ITERATIONS
from handopt.families.serial.kernels.boundary import ISOLATION_STEPS
from handopt.rank import aggregate_designs
from handopt.sweep.optimize import level_path, level_resolutions, optimize
from handopt.sweep.refine import refine
from handopt.sweep.runner import run_sweep

SMALL = """
name: small
seed: 2
objects: [T3, T9]
resolution: {joint_samples: 4, pose_step: 20 mm, angle_step: 30 deg, commands: 12, boundary_iterations: 16}
families:
  serial:
    topologies: [RR, RP, RRR]
    sampler: sobol
    count: 15
    allocation: equal
    palm: {values: [60 mm, 100 mm]}
    d: {range: [30 mm, 60 mm]}
    phi_1: {range: [-20 deg, 20 deg]}
    phi: {range: [-60 deg, 60 deg]}
"""
QUIET = lambda msg: None  # noqa: E731


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "handopt", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("opt")
    cfg = load_config_text(SMALL, "small.yaml")
    run_sweep(cfg, tmp / "full.parquet", jobs=2, progress=False, log=QUIET)
    (tmp / "small.yaml").write_text(SMALL)
    return cfg, tmp


def _top(path, k):
    agg = aggregate_designs(pd.read_parquet(path))
    return agg.sort_values(["H", "design_id"], ascending=[False, True])["design_id"].head(k).tolist()


def test_levels_coarsen_to_the_config_resolution():
    cfg = load_config_text(SMALL, "small.yaml")
    levels = level_resolutions(cfg.resolution, get("serial"), 3)
    assert levels[-1] == cfg.resolution
    # twice the step where the test box's 20 mm margin allows it, else the margin
    assert levels[0].pose_step == pytest.approx(0.02) and levels[0].angle_step == pytest.approx(
        2 * cfg.resolution.angle_step)
    wide = level_resolutions(cfg.resolution.model_copy(update={"pose_step": 0.008}), get("serial"), 3)
    assert wide[0].pose_step == pytest.approx(0.016)
    assert [r.joint_samples for r in levels] == sorted(r.joint_samples for r in levels)
    assert level_path("out/r.parquet", 0, 3).name == "r.level0.parquet"
    assert [r.wrench_sets for r in levels] == ["cageable", "all", "all"]
    # the command sample is the config's at every level; the graph only at the last
    assert [r.commands for r in levels] == [cfg.resolution.commands] * 3
    assert [r.manipulation for r in levels] == [False, False, True]
    # level 0 bisects only; the later levels refine as the config says
    assert [r.boundary_iterations for r in levels] == [5, 16, 16]
    assert COARSE_BOUNDARY_ITERATIONS == ISOLATION_STEPS
    # a family coarsens only its own fields, so its designs' ids at a level change only
    # with what that level coarsens: the serial levels keep the fractal fields ...
    fields = ("fractal_angle_step", "fractal_offsets")
    assert all(getattr(r, f) == getattr(cfg.resolution, f) for r in levels for f in fields)
    # ... and a fractal config's levels coarsen the test poses' angle step, nothing else
    fractal = level_resolutions(cfg.resolution, get("fractal"), 3)
    assert [r.fractal_angle_step for r in fractal] == pytest.approx(
        [2 * cfg.resolution.fractal_angle_step, 2 ** 0.5 * cfg.resolution.fractal_angle_step,
         cfg.resolution.fractal_angle_step])
    assert all(r.model_copy(update={"fractal_angle_step": cfg.resolution.fractal_angle_step}) == cfg.resolution
               for r in fractal)


FRACTAL = """
name: small-fractal
seed: 1
objects: [T3, T5]
families:
  fractal:
    sampler: grid
    n: {values: [1, 2]}
    k_s: {values: [1.0e-3, 0.03, 0.1]}
"""


def test_optimize_coarsens_a_fractal_configs_test_poses(tmp_path):
    from handopt.families.fractal.evaluate import grasp_test_poses
    from handopt.objects import builtin

    cfg = load_config_text(FRACTAL, "fractal.yaml")
    run_sweep(cfg, tmp_path / "full.parquet", jobs=2, progress=False, log=QUIET)
    said = []
    s = optimize(cfg, tmp_path / "opt.parquet", jobs=2, top=1, n_levels=3, progress=False, log=said.append)
    assert "test poses every 30 deg" in said[0]
    # level 0 grasps the square at half the orientations (3 of 6 per offset)
    family = get("fractal")
    steps = [family.settings(cfg.model_copy(update={"resolution": lv.resolution})).angle_step for lv in s.levels]
    assert [len(grasp_test_poses(builtin("T3"), cfg.resolution.fractal_offsets, a)) for a in steps] == [9, 15, 18]
    full, opt = pd.read_parquet(tmp_path / "full.parquet"), pd.read_parquet(tmp_path / "opt.parquet")
    assert s.levels[0].evaluated == full["design_id"].nunique() == 6
    assert opt["design_id"].nunique() < 6
    m = opt.merge(full, on=["design_id", "object"], suffixes=("", "_full"))
    assert len(m) == len(opt)
    for c in ("stable_fraction", "mean_min_stiffness", "mean_contacts", "mean_preload"):
        assert np.array_equal(m[c], m[c + "_full"]), c
    # the exhaustive best (two designs tie there; optimize breaks ties by config order)
    agg = aggregate_designs(full).set_index("design_id")["stable_fraction"]
    assert s.top[0][2] == agg.max() > 0 and agg[s.top[0][0]] == agg.max()


def test_optimize_finds_the_exhaustive_top_and_writes_its_rows(small):
    cfg, tmp = small
    s = optimize(cfg, tmp / "opt.parquet", jobs=2, top=3, n_levels=3, progress=False, log=QUIET)
    assert [d for d, _, _ in s.top] == _top(tmp / "full.parquet", 3)
    full, opt = pd.read_parquet(tmp / "full.parquet"), pd.read_parquet(tmp / "opt.parquet")
    n_designs = full["design_id"].nunique()
    assert s.levels[0].evaluated == n_designs
    assert opt["design_id"].nunique() < n_designs  # the last level scored a shortlist only
    m = opt.merge(full, on=["design_id", "object"], suffixes=("", "_full"))
    assert len(m) == len(opt)
    for c in ("manipulability", "manipulability_free", "cageable_fraction", "rest_states", "reorientation_range"):
        assert np.array_equal(m[c], m[c + "_full"]), c
    # level 0 computes wrench sets at cageable test poses only, level 1 everywhere
    coarse = [pd.read_parquet(level_path(tmp / "opt.parquet", i, 3)) for i in range(2)]
    valid = coarse[0]["valid"]
    assert valid.any() and coarse[0].loc[valid, "manipulability_free"].isna().all()
    assert coarse[0]["manipulability"].notna().all()
    assert coarse[1]["manipulability_free"].notna().all()
    for lv in s.levels[1:]:
        n, depth = lv.rounds[-1]
        assert depth <= n / 2 or n == n_designs  # the stopping rule held
    # a re-run resumes every level: nothing new is scored, the same winners
    again = optimize(cfg, tmp / "opt.parquet", jobs=1, top=3, n_levels=3, progress=False, log=QUIET)
    assert [d for d, _, _ in again.top] == [d for d, _, _ in s.top]
    assert all(lv.seconds < 5 for lv in again.levels)


def test_shortlists_grow_where_the_final_winner_lies_deep_in_an_earlier_level(monkeypatch, tmp_path):
    """Two adjacent levels may agree while the final winner sits deep in level 0's list:
    the level-1 shortlist must then grow (and so find a better design it had left out).
    Synthetic scores per level stand in for the sweeps."""
    import handopt.sweep.optimize as opt_mod
    import handopt.sweep.runner as runner
    from handopt.sweep.sampling import sample_designs

    cfg = load_config_text(SMALL, "small.yaml")
    base = sample_designs(cfg)
    n = len(base)
    assert n >= 16
    key = lambda d: (d.topology, tuple(sorted(d.params.items())))  # noqa: E731  (the same at every level)
    index = {key(d): i for i, d in enumerate(base)}
    B, A, C = 0, 6, 11  # level-0 ranks 1, 7 and 12 (level 0 ranks design i at i + 1)
    s0 = {i: float(n - i) for i in range(n)}
    s1 = {**s0, B: 100.0, A: 90.0, C: 200.0}
    s2 = {**s0, B: 50.0, A: 100.0, C: 300.0}
    scored = []

    def fake_scores(path, designs, metric):
        name = Path(path).name
        table = s0 if "level0" in name else (s1 if "level1" in name else s2)
        return np.array([table[index[key(d)]] for d in designs])

    def fake_sweep(cfg_, path, select=None, **kw):
        chosen = select(sample_designs(cfg_))
        scored.append((Path(path).name, {index[key(d)] for d in chosen}))
        return SimpleNamespace(seconds=0.0, errors=0, interrupted="")

    monkeypatch.setattr(opt_mod, "_scores", fake_scores)
    monkeypatch.setattr(runner, "run_sweep", fake_sweep)
    s = optimize(cfg, tmp_path / "o.parquet", top=1, n_levels=3, progress=False, log=QUIET)
    # adjacent levels alone stop at A (level 1's shortlist of 8 agrees with levels 0 and 2);
    # A's level-0 rank 7 is below the top half of that shortlist, so level 1 grows, finds C
    assert s.top[0][0] == base[C].design_id
    level1 = set().union(*(ids for name, ids in scored if "level1" in name))
    # the list grows to twice the depth the winner reached: 2 · 7 = 14, and then, C's own
    # level-0 rank 12 being > 14 / 2, to 2 · 12 = 24 (or every design)
    assert C in level1 and len(level1) == min(n, 24)
    assert s.levels[1].checks == [(8, 7), (14, 12)]


def test_refine_improves_records_and_resumes(small):
    cfg, tmp = small
    rows = pd.read_parquet(tmp / "full.parquet")
    out = tmp / "refined.parquet"
    s = refine(cfg, rows, out, top=2, budget=6, jobs=2, log=QUIET)
    assert s.evaluated > 0 and len(s.searches) == 2
    scored = aggregate_designs(pd.read_parquet(out)).set_index("design_id")["H"]
    for se in s.searches:
        assert se.best_score >= se.start_score
        assert 1 <= se.evaluations <= 6
        for did, v in se.history:  # every scored design is a row of the output (or of the results)
            assert did in scored.index or did == se.start.design_id
            if did in scored.index:
                assert scored[did] == v
        if se.best is not se.start:  # reproducible by `score` from the design's parameters
            from handopt.score import design_summary, score_design

            spec = json.dumps({"family": "serial", "topology": se.best.topology, **se.best.params})
            assert design_summary(score_design(spec, cfg))["H"] == se.best_score
    again = refine(cfg, rows, out, top=2, budget=6, jobs=1, log=QUIET)
    assert again.evaluated == 0
    assert [a.best_score for a in again.searches] == [b.best_score for b in s.searches]


def test_cli_bad_input(small):
    cfg, tmp = small
    conf = str(tmp / "small.yaml")
    full = str(tmp / "full.parquet")
    cases = [
        (("optimize", conf, "--top", "999", "-o", str(tmp / "x.parquet")), "only 30 designs"),
        (("refine", full, "--config", conf, "--budget", "0"), "--budget"),
        (("refine", full, "--config", conf, "--top", "999"), "holds only 30 designs"),
        (("refine", full, "--config", conf, "--optimizer", "simplex"), "--optimizer"),
        (("refine", full, "--config", "configs/smoke.yaml"), "another config"),
    ]
    for args, words in cases:
        r = _cli(*args)
        assert r.returncode == 2 and words in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
