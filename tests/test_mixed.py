"""Both families in one sweep: stored together, ranked family by family (docs/model.md §7–8)."""
import io
import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from handopt.cli.main import main
from handopt.config import load_config_text
from handopt.families.registry import FAMILIES
from handopt.rank import aggregate_designs
from handopt.sweep.results import read_results
from handopt.sweep.runner import run_sweep
from handopt.sweep.store import StoreError

MODEL_REVISION = {name: f.revision for name, f in FAMILIES.items()}

MIXED = """\
seed: 3
objects: [T1, T3]
resolution: {joint_samples: 4, pose_step: 20 mm, angle_step: 30 deg, commands: 8, fractal_angle_step: 45 deg,
             fractal_offsets: [0 mm]}
families:
  serial: {topologies: [RR], count: 1, palm: {values: [80 mm]}}
  fractal: {n: {values: [1, 2]}}
"""


def test_mixed_families_sweep_and_rank(tmp_path):
    cfg = load_config_text(MIXED, str(tmp_path / "mixed.yaml"))
    out = tmp_path / "mixed.parquet"
    s = run_sweep(cfg, out, jobs=1, progress=False)
    assert s.done == 6 and s.errors == 0
    df = read_results(out)
    assert set(df["family"]) == {"serial", "fractal"}
    fr = df[df["family"] == "fractal"]
    se = df[df["family"] == "serial"]
    # each family fills its own metrics and leaves the other's empty
    assert fr["stable_fraction"].notna().all() and fr["manipulability"].isna().all()
    assert se["manipulability"].notna().all() and se["stable_fraction"].isna().all()
    assert set(fr["topology"]) == {"n1", "n2"} and np.isnan(fr["palm"]).all()
    agg = aggregate_designs(df)
    assert agg[agg["family"] == "fractal"]["H"].isna().all()
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert r.exit_code == 0, r.output
    assert "# fractal family, ranked by stable_fraction" in r.output
    assert "# serial family, ranked by H" in r.output
    r = CliRunner().invoke(main, ["rank", str(out), "--family", "fractal", "--by-topology", "--format", "json"])
    summary = json.loads(r.output)
    assert {row["topology"] for row in summary} == {"n1", "n2"}
    # machine formats: one parseable document for both families, each ranked by its own metric
    r = CliRunner().invoke(main, ["rank", str(out), "--format", "json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert [row["family"] for row in rows] == ["fractal"] * 2 + ["serial"]
    assert rows[0]["stable_fraction"] >= rows[1]["stable_fraction"]
    r = CliRunner().invoke(main, ["rank", str(out), "--format", "csv", "--by-topology"])
    assert r.exit_code == 0, r.output
    assert r.output.count("family,topology") == 1
    table = pd.read_csv(io.StringIO(r.output))
    assert table["family"].tolist() == ["fractal", "fractal", "serial"] and table["count"].tolist() == [1, 1, 1]
    assert set(table["topology"][:2]) == {"n1", "n2"} and table["best"][0] >= table["best"][1]


def test_mixed_sweep_is_the_same_on_one_and_two_workers(tmp_path):
    """Two fractal designs, fewer than 8 per worker: on two workers a task, so a part
    file, per (design, object) pair, on one a task per design; the same rows either way."""
    cfg = load_config_text(MIXED, str(tmp_path / "mixed.yaml"))
    frames = []
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}.parquet"
        s = run_sweep(cfg, out, jobs=jobs, progress=False)
        assert (s.done, s.errors) == (6, 0)
        # the serial group, then the fractal pairs (two workers) or designs (one)
        assert len(list(out.glob("part-*.parquet"))) == 1 + 2 * (2 if jobs == 2 else 1)
        df = read_results(out).drop(columns=["eval_seconds"])
        frames.append(df.sort_values(["design_id", "object"]).reset_index(drop=True))
    pd.testing.assert_frame_equal(frames[0], frames[1])


def test_results_of_another_model_revision_are_not_resumed(tmp_path):
    """The manifest keeps each family's model revision; a resume that would mix rows of
    two models is refused (a manifest from before revisions holds revision 1)."""
    mixed = load_config_text(MIXED, str(tmp_path / "mixed.yaml"))
    serial = load_config_text(MIXED.replace("  fractal: {n: {values: [1, 2]}}\n", "").replace("count: 1", "count: 2"),
                              str(tmp_path / "s.yaml"))
    for cfg, families, total in ((mixed, ("serial", "fractal"), 6), (serial, ("serial",), 4)):
        out = tmp_path / f"{len(families)}.parquet"
        first = run_sweep(cfg, out, jobs=1, limit=1, progress=False).done
        assert 0 < first < total
        man = json.loads((out / "_manifest.json").read_text())
        assert man["model_revision"] == {f: MODEL_REVISION[f] for f in families}
        del man["model_revision"]          # as written before revisions were kept
        (out / "_manifest.json").write_text(json.dumps(man))
        parts = sorted(out.glob("part-*.parquet"))
        fam = families[-1]  # both families are past revision 1 now
        assert MODEL_REVISION[fam] > 1
        with pytest.raises(StoreError, match=f"another model .*{fam} model revision 1 there, "
                                             f"{MODEL_REVISION[fam]} here.*--overwrite"):
            run_sweep(cfg, out, jobs=1, progress=False)
        assert sorted(out.glob("part-*.parquet")) == parts          # nothing lost on refusal
        s = run_sweep(cfg, out, jobs=1, progress=False, overwrite=True)
        assert (s.skipped, s.done) == (0, total)


def test_rank_of_both_families_by_one_familys_metric_and_of_unfinished_designs(tmp_path):
    """A serial-only metric ranks the serial designs (the fractal ones are left out with a
    note) instead of failing the command; designs with fewer objects than the manifest
    lists are counted and their n_objects shown."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = tmp_path / "mixed.parquet"
    run_sweep(load_config_text(MIXED, str(tmp_path / "mixed.yaml")), out, jobs=1, progress=False)
    for args in (["--metric", "H_norm"], ["--pareto", "H,cageable_fraction"]):
        r = CliRunner().invoke(main, ["rank", str(out), *args])
        assert r.exit_code == 0, r.output
        assert "# serial family" in r.output and "# fractal family" not in r.output
        assert "the fractal designs are left out" in r.output
    r = CliRunner().invoke(main, ["rank", str(out), "--metric", "stable_fraction", "--pareto", "H"])
    assert r.exit_code == 2 and "no family has all of stable_fraction, H" in r.output
    r = CliRunner().invoke(main, ["rank", str(out), "--pareto", ","])
    assert r.exit_code == 2 and "--pareto: expected comma-separated metric names" in r.output
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert "fewer objects" not in r.output and "n_objects" not in r.output
    # drop the n2 design's T1 row, as an interrupted sweep would leave it
    for part in out.glob("part-*.parquet"):
        t = pq.read_table(part).to_pandas()
        if (t["topology"] == "n2").all():
            pq.write_table(pq.read_table(part).filter(pa.array((t["object"] != "T1").to_numpy())), part)
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert r.exit_code == 0, r.output
    assert "1 of 2 fractal designs has good results on fewer objects than 2" in r.output
    assert "n_objects" in r.output.split("# serial")[0] and "n_objects" not in r.output.split("# serial")[1]
