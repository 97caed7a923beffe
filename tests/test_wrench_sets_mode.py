"""``resolution.wrench_sets: cageable``: the wrench sets only at the cageable test poses
(docs/model.md §6). Every metric but ``manipulability_free`` is the full path's. And
``resolution.manipulation: false``: no manipulation graph (§11), its four columns NaN,
every other metric the full path's."""
import math
import subprocess
import sys

import pytest

from handopt.config import ConfigError, Constants, Resolution, load_config_text
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.evaluate import evaluate_serial_group
from handopt.families.serial.metrics import MANIPULATION_METRICS, METRICS
from handopt.objects import builtin
from handopt.sweep.sampling import sample_designs

C = Constants()
RES = Resolution(joint_samples=6, pose_step=0.02, angle_step=math.radians(30), commands=32)
# a finger geometry at two palms (one shared table) and two other topologies
GROUPS = [[SerialDesign("RRR", p, (0.05, 0.04, 0.03), (0.0, 0.3, 0.3)) for p in (0.06, 0.08)],
          [SerialDesign("RPR", 0.08, (0.05, 0.03, 0.03), (0.1, 0.0, 0.4))],
          [SerialDesign("RR", 0.06, (0.06, 0.05), (0.2, 0.5))]]


@pytest.mark.parametrize("oid", ["T1", "T3", "T7", "T9"])
@pytest.mark.parametrize("gi", range(len(GROUPS)))
def test_cageable_mode_keeps_every_metric_but_the_free_one(gi, oid):
    shape, designs = builtin(oid), GROUPS[gi]
    ids = [f"mode{gi}-{k}" for k in range(len(designs))]
    full = evaluate_serial_group(designs, shape, RES, C, 0, ids)
    cage = evaluate_serial_group(designs, shape, RES.model_copy(update={"wrench_sets": "cageable"}), C, 0, ids)
    assert any(r["cageable_fraction"] > 0 for r in full)  # the case tests something
    for a, b in zip(full, cage):
        assert math.isnan(b["manipulability_free"]) and not math.isnan(a["manipulability_free"])
        for m in METRICS + MANIPULATION_METRICS:
            if m != "manipulability_free":
                assert b[m] == pytest.approx(a[m], rel=1e-12, abs=1e-15), m
        assert b["valid"] == a["valid"]


CFG = """
name: modes
objects: [T3]
resolution: {joint_samples: 4, commands: 8%s}
families:
  serial: {topologies: [RR], sampler: grid, palm: {values: [80 mm]}, d: {values: [50 mm]},
           phi: {values: [0 deg]}}
"""


@pytest.mark.parametrize("mode", ["all", "cageable"])
@pytest.mark.parametrize("oid", ["T3", "T9"])
@pytest.mark.parametrize("gi", range(len(GROUPS)))
def test_no_manipulation_graph_keeps_every_other_metric(gi, oid, mode):
    shape, designs = builtin(oid), GROUPS[gi]
    ids = [f"graph{gi}-{k}" for k in range(len(designs))]
    res = RES.model_copy(update={"wrench_sets": mode})
    full = evaluate_serial_group(designs, shape, res, C, 0, ids)
    bare = evaluate_serial_group(designs, shape, res.model_copy(update={"manipulation": False}), C, 0, ids)
    assert any(r["rest_states"] > 0 for r in full)  # the case tests something
    for a, b in zip(full, bare):
        for m in MANIPULATION_METRICS:
            assert math.isnan(b[m]) and not math.isnan(a[m]), m
        for m in METRICS:
            if not math.isnan(a[m]):
                assert b[m] == a[m], m  # the same floods cage, the same kernels score
        assert b["valid"] == a["valid"]


def test_the_manipulation_switch_is_read_hashed_and_refused_with_its_line(tmp_path):
    plain = load_config_text(CFG % "", "modes.yaml")
    same = load_config_text(CFG % ", manipulation: true", "modes.yaml")
    bare = load_config_text(CFG % ", manipulation: false", "modes.yaml")
    assert plain.resolution.manipulation and not bare.resolution.manipulation
    assert plain.hash() == same.hash() != bare.hash()
    assert [d.design_id for d in sample_designs(plain)] == [d.design_id for d in sample_designs(bare)]
    with pytest.raises(ConfigError) as e:
        load_config_text(CFG % ", manipulation: 'no'", "modes.yaml")
    msg = str(e.value)
    assert "modes.yaml:4" in msg and "manipulation" in msg and "true or false" in msg
    bad = _rank(_swept(tmp_path, ", manipulation: false"), "--metric", "rest_states")
    assert bad.returncode == 2 and "'rest_states' has no value" in bad.stderr
    assert "resolution.manipulation: false" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_the_mode_leaves_ids_and_the_default_hash_alone():
    plain = load_config_text(CFG % "", "modes.yaml")
    same = load_config_text(CFG % ", wrench_sets: all", "modes.yaml")
    cage = load_config_text(CFG % ", wrench_sets: cageable", "modes.yaml")
    assert plain.resolution.wrench_sets == "all" and cage.resolution.wrench_sets == "cageable"
    assert plain.hash() == same.hash() != cage.hash()  # a dataset of one mode is not resumed in the other
    assert [d.design_id for d in sample_designs(plain)] == [d.design_id for d in sample_designs(cage)]


def test_a_bad_mode_is_refused_with_its_line():
    with pytest.raises(ConfigError) as e:
        load_config_text(CFG % ", wrench_sets: some", "modes.yaml")
    msg = str(e.value)
    assert "modes.yaml:4" in msg and "wrench_sets" in msg and "all, cageable" in msg


def _swept(tmp_path, extra: str):
    """A sweep of CFG with ``extra`` resolution settings; its output path."""
    from handopt.sweep.runner import run_sweep

    out = tmp_path / "modes.parquet"
    run_sweep(load_config_text(CFG % extra, "modes.yaml"), out, jobs=1, progress=False, log=lambda msg: None)
    return out


def _rank(out, *args):
    return subprocess.run([sys.executable, "-m", "handopt", "rank", str(out), *args], capture_output=True,
                          text=True, timeout=300)


def test_rank_refuses_the_metric_a_cageable_sweep_did_not_compute(tmp_path):
    out = _swept(tmp_path, ", wrench_sets: cageable")
    bad = _rank(out, "--metric", "manipulability_free")
    assert bad.returncode == 2 and "'manipulability_free' has no value" in bad.stderr
    assert "wrench_sets: cageable" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    ok = _rank(out)
    assert ok.returncode == 0 and "ranked by H" in ok.stdout


def test_rank_counts_only_valid_designs_when_it_looks_for_a_metric():
    """Invalid designs score 0 everywhere; a metric NaN for every valid design is still absent."""
    import pandas as pd

    from handopt.rank import families_with

    designs = pd.DataFrame({"design_id": ["a", "b"], "family": "serial", "topology": "RR", "valid": [True, False],
                            "H": [0.2, 0.0], "manipulability_free": [float("nan"), 0.0]})
    with pytest.raises(KeyError, match="'manipulability_free' has no value"):
        families_with(designs, "manipulability_free")
    keep, left_out = families_with(designs, "H")
    assert list(keep) == ["serial"] and not left_out
