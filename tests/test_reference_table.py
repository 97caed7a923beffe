"""The full study's reference table (benchmarks/data/) and the tool that writes and checks it.

The table is the exhaustive ``configs/modelw.yaml`` sweep, too long to run in CI, so
these tests check that it still describes that config under today's model (same config
hash, same model revision, the same 6250 designs) and that today's evaluation gives its
H for a few cheap designs to the identity rule's 1e-9; and that ``reference.py`` writes
a table that reads back exactly and refuses results that disagree with it.
"""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handopt.config import load_config, load_config_text
from handopt.families.registry import revisions
from handopt.rank import aggregate_designs
from handopt.score import score_design
from handopt.sweep.runner import run_sweep
from handopt.sweep.sampling import sample_designs

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "benchmarks" / "data" / "modelw-r3.csv"
QUIET = lambda msg: None  # noqa: E731


def _tool():
    spec = importlib.util.spec_from_file_location("reference_tool", ROOT / "benchmarks" / "reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def table():
    """(the table, its JSON, configs/modelw.yaml)."""
    ref = pd.read_csv(TABLE, dtype={"design_id": str})
    meta = json.loads(TABLE.with_suffix(".json").read_text())
    return ref, meta, load_config(ROOT / "configs" / "modelw.yaml")


def test_table_is_the_study_of_todays_config_and_model(table):
    ref, meta, cfg = table
    assert meta["config_hash"] == cfg.hash(), "configs/modelw.yaml changed: run the study and write the table again"
    assert meta["model_revision"] == revisions(cfg), "the model revision changed: write the table again"
    ids = {d.design_id for d in sample_designs(cfg)}
    assert len(ref) == len(ids) == 6250
    assert set(ref["design_id"]) == ids
    assert ref["H"].is_monotonic_decreasing  # best first
    assert np.isfinite(ref["H"]).all() and (ref["H"] >= 0).all()
    assert meta["commit"] and meta["date"]


def test_todays_evaluation_gives_the_tables_H(table):
    """Two of the cheapest designs (an R and a P, from the middle of the ranking) and the
    study's best, scored now at the study's resolution."""
    ref, _, cfg = table
    middle = [ref[ref["topology"] == t] for t in ("R", "P")]
    for row in [m.iloc[len(m) // 2] for m in middle] + [ref.iloc[0]]:
        got = score_design(row["design_id"], cfg, jobs=2)
        assert len(got) == 10 and (got["error"].fillna("") == "").all()
        h = aggregate_designs(got)["H"].iloc[0]
        assert h == pytest.approx(row["H"], rel=1e-9, abs=1e-12), (row["topology"], row["design_id"])


SMALL = """
name: small-ref
seed: 4
objects: [T3]
resolution: {joint_samples: 4, pose_step: 20 mm, angle_step: 30 deg, commands: 12, boundary_iterations: 16}
families:
  serial:
    topologies: [R, RR]
    sampler: sobol
    count: 6
    allocation: equal
    palm: {values: [60 mm]}
    d: {range: [30 mm, 60 mm]}
    phi_1: {range: [-20 deg, 20 deg]}
    phi: {range: [-60 deg, 60 deg]}
"""


def test_write_then_check_round_trip_and_refusals(tmp_path, monkeypatch, capsys):
    tool = _tool()
    monkeypatch.setattr(tool, "DATA", tmp_path / "data")
    cfg = load_config_text(SMALL, "small.yaml")
    out = tmp_path / "small.parquet"
    run_sweep(cfg, out, jobs=1, progress=False, log=QUIET)
    tool.write(out, "small-r", commit="abc123", date="2026-12-21")
    csv = tmp_path / "data" / "small-r.csv"
    ref = pd.read_csv(csv, dtype={"design_id": str})
    agg = aggregate_designs(pd.read_parquet(out)).set_index("design_id")
    # floats read back exactly, best first
    assert (ref["H"].to_numpy() == agg.loc[ref["design_id"], "H"].to_numpy()).all()
    assert ref["H"].is_monotonic_decreasing
    assert tool.check(out, csv, top=3) == 0
    assert "top 3: 3/3" in capsys.readouterr().out
    # a design whose H moved by more than the identity rule: refused
    bad = ref.copy()
    bad.loc[0, "H"] *= 1 + 1e-6
    bad.to_csv(csv, index=False)
    assert tool.check(out, csv, top=3) == 1
    assert "H differs" in capsys.readouterr().out
    # a design the table lacks (as a refined one): refused, unless --new-ok, which compares it
    ref.iloc[1:].to_csv(csv, index=False)
    assert tool.check(out, csv, top=0) == 1
    assert "not in the reference: 1" in capsys.readouterr().out
    assert tool.check(out, csv, top=0, new_ok=True) == 0
    text = capsys.readouterr().out
    ratio = ref["H"].iloc[0] / ref["H"].iloc[1]
    assert f"{ref['design_id'].iloc[0]}" in text and f"is {ratio:.4g}x the reference's best" in text
    # results of another config: refused
    ref.to_csv(csv, index=False)
    other = tmp_path / "other.parquet"
    run_sweep(load_config_text(SMALL.replace("seed: 4", "seed: 5"), "other.yaml"), other, jobs=1,
              progress=False, log=QUIET)
    assert tool.check(other, csv, top=3) == 1
    assert "config hash" in capsys.readouterr().out


def test_write_refuses_an_unfinished_sweep(tmp_path, monkeypatch):
    tool = _tool()
    monkeypatch.setattr(tool, "DATA", tmp_path / "data")
    cfg = load_config_text(SMALL, "small.yaml")
    out = tmp_path / "part.parquet"
    run_sweep(cfg, out, jobs=1, progress=False, log=QUIET, select=lambda ds: ds[:2])
    with pytest.raises(SystemExit, match="finish the sweep"):
        tool.write(out, "part", commit="abc", date=None)
    assert not (tmp_path / "data").exists() or not list((tmp_path / "data").iterdir())
