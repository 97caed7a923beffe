"""A results directory that says what it holds (new-user review, findings 4, 5, 6 and 9):
designs with no rows yet are counted, part files carry their config's hash (a part of
another config is refused, not ranked or counted as done), a corrupt manifest is told
apart from another config's and rebuilt where the parts allow, and a part being written
has a name no ``*.parquet`` glob matches."""
import fnmatch
import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from handopt import rank as rk
from handopt.cli.main import main
from handopt.config import load_config
from handopt.sweep import store as store_mod
from handopt.sweep.results import ResultsError, read_results
from handopt.sweep.runner import run_sweep
from handopt.sweep.store import MANIFEST, ResultStore, StoreError

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"  # 6 designs x 2 objects
KEY = b"handopt.config_hash"  # a part file's schema metadata: the hash of its config


def parts(out):
    return sorted(Path(out).glob("part-*.parquet"))


def comparable(df):
    return df.drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)


def strip_hashes(out):
    """Rewrite every part without schema metadata, as a handopt before hashes wrote it."""
    for p in parts(out):
        t = pq.read_table(p)
        pq.write_table(t.replace_schema_metadata(None), p)
        assert pq.read_schema(p).metadata is None or KEY not in pq.read_schema(p).metadata


@pytest.fixture(scope="module")
def cfg():
    return load_config(TINY)


@pytest.fixture(scope="module")
def whole(cfg, tmp_path_factory):
    out = tmp_path_factory.mktemp("whole") / "r.parquet"
    s = run_sweep(cfg, out, jobs=1, progress=False)
    assert (s.done, s.errors) == (12, 0)
    return out


@pytest.fixture(scope="module")
def other(cfg, tmp_path_factory):
    """A dataset of another config (another seed: other designs, another hash)."""
    out = tmp_path_factory.mktemp("other") / "o.parquet"
    s = run_sweep(cfg.model_copy(update={"seed": cfg.seed + 1}), out, jobs=1, limit=1, progress=False)
    assert s.done == 2
    return out


# --------------------------------------------------------------------------- (4) designs with no rows
def test_rank_notes_the_designs_with_no_rows_at_all(cfg, whole, tmp_path):
    out = tmp_path / "half.parquet"
    run_sweep(cfg, out, jobs=1, limit=2, progress=False)  # as an interrupted sweep leaves it
    total = json.loads((out / MANIFEST).read_text())["designs_total"]
    assert total == 6
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert r.exit_code == 0, r.output
    notes = [line for line in r.output.splitlines() if "none yet" in line]
    assert notes == [("handopt: 2 of 6 designs have results; 4 have none yet (an unfinished sweep: re-run it "
                      "to resume; a sweep with --limit, --sample or --designs has only the designs it chose)")], r.output
    for fmt in ("csv", "json"):  # a note on stderr only: the document still parses
        r = CliRunner().invoke(main, ["rank", str(out), "--format", fmt])
        assert r.exit_code == 0 and "2 of 6 designs have results" in r.output, r.output
    r = CliRunner().invoke(main, ["rank", str(whole)])
    assert r.exit_code == 0 and "none yet" not in r.output, r.output
    rows = read_results(out)
    assert rk.expected_designs(out) == 6 and rk.expected_designs(parts(out)[0]) is None
    assert rk.missing_designs(rows, None) is None and rk.missing_designs(rows, 2) is None
    assert rk.missing_designs(rows, 3).startswith("2 of 3 designs have results; 1 has none yet")


# --------------------------------------------------------------------------- (5) another config's parts
def test_every_part_carries_its_config_hash(cfg, whole):
    for p in parts(whole):
        meta = pq.read_schema(p).metadata
        assert meta[KEY].decode() == cfg.hash(), p


def test_a_sweep_refuses_another_configs_part_and_overwrite_removes_it(cfg, whole, other, tmp_path):
    out = tmp_path / "mixed.parquet"
    shutil.copytree(whole, out)
    for p in parts(out)[1:]:
        p.unlink()  # an unfinished sweep of cfg...
    kept = pq.read_table(parts(out)[0]).num_rows
    assert 0 < kept < 12
    alien = out / "part-fromanother.parquet"
    shutil.copy(parts(other)[0], alien)  # ...with another config's rows copied in
    before = parts(out)
    with pytest.raises(StoreError) as exc:
        run_sweep(cfg, out, jobs=1, progress=False)
    msg = str(exc.value)
    assert "\n" not in msg and alien.name in msg and str(out) in msg, msg
    assert "another config" in msg and "move it out" in msg and "--overwrite" in msg, msg
    assert parts(out) == before and not (out / "_lock").exists()  # nothing removed, nothing counted
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--no-progress"])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and alien.name in r.output, r.output
    said = []
    s = run_sweep(cfg, out, jobs=1, progress=False, overwrite=True, log=said.append)
    assert (s.skipped, s.done) == (kept, 12 - kept), s  # this config's part kept, the alien not counted
    assert not alien.exists() and any(alien.name in line and "another config" in line for line in said), said
    pd.testing.assert_frame_equal(comparable(read_results(out)), comparable(read_results(whole)))


def test_rank_refuses_another_configs_part(whole, other, tmp_path):
    out = tmp_path / "mixed.parquet"
    shutil.copytree(whole, out)
    alien = out / "part-fromanother.parquet"
    shutil.copy(parts(other)[0], alien)
    with pytest.raises(ResultsError, match=r"1 part file \(part-fromanother\.parquet\) holds results of another "
                                           r"config .*move it out"):
        read_results(out)
    for cmd in (["rank", str(out)], ["plot", "ranking", str(out), "-o", str(tmp_path / "r.png")]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 2, r.output
        assert r.output.count("\n") == 1 and alien.name in r.output and str(out) in r.output, r.output
    alien.unlink()
    assert len(read_results(out)) == 12


def test_parts_written_before_hashes_are_accepted(cfg, whole, tmp_path):
    out = tmp_path / "old.parquet"
    shutil.copytree(whole, out)
    strip_hashes(out)
    pd.testing.assert_frame_equal(read_results(out), read_results(whole))
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert r.exit_code == 0, r.output
    s = run_sweep(cfg, out, jobs=1, progress=False)
    assert (s.skipped, s.done) == (12, 0)


# --------------------------------------------------------------------------- (6) a corrupt manifest
@pytest.mark.parametrize("damage", ["{\"config\": {\"na", "", "null", "[]"])
def test_a_corrupt_manifest_is_rebuilt_when_every_part_is_this_configs(cfg, whole, tmp_path, damage):
    out = tmp_path / "m.parquet"
    run_sweep(cfg, out, jobs=1, limit=2, progress=False)
    (out / MANIFEST).write_text(damage)
    said = []
    s = run_sweep(cfg, out, jobs=1, progress=False, log=said.append)
    assert (s.skipped, s.done) == (4, 8), s
    rebuilt = [line for line in said if "corrupt" in line]
    assert len(rebuilt) == 1 and str(out / MANIFEST) in rebuilt[0] and "rewritten" in rebuilt[0], said
    assert json.loads((out / MANIFEST).read_text())["config_hash"] == cfg.hash()
    pd.testing.assert_frame_equal(comparable(read_results(out)), comparable(read_results(whole)))


def test_a_corrupt_manifest_over_parts_of_unknown_config_is_its_own_error(cfg, tmp_path):
    out = tmp_path / "m.parquet"
    run_sweep(cfg, out, jobs=1, progress=False)
    strip_hashes(out)  # nothing says whose they are
    (out / MANIFEST).write_text("{garbage")
    before = {p.name: p.read_bytes() for p in parts(out)}
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--no-progress"])
    assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
    assert "different config" not in r.output, r.output
    assert f"{out / MANIFEST} is corrupt" in r.output, r.output
    n = len(parts(out))
    assert n > 1 and f"{n} of {n} part files are not marked as this config's" in r.output, r.output
    assert f"--overwrite to discard all {n} part files" in r.output, r.output
    assert {p.name: p.read_bytes() for p in parts(out)} == before and not (out / "_lock").exists()
    s = run_sweep(cfg, out, jobs=1, progress=False, overwrite=True)
    assert (s.skipped, s.done) == (0, 12)
    assert all(pq.read_schema(p).metadata[KEY].decode() == cfg.hash() for p in parts(out))


def test_a_corrupt_manifest_over_another_configs_part_is_refused(cfg, other, tmp_path):
    out = tmp_path / "m.parquet"
    run_sweep(cfg, out, jobs=1, limit=1, progress=False)
    shutil.copy(parts(other)[0], out / "part-fromanother.parquet")
    (out / MANIFEST).write_text("")
    with pytest.raises(StoreError, match=r"is corrupt .*1 of 2 part files is not marked as this config's "
                                         r"\(part-fromanother\.parquet: another config\), so it cannot be rebuilt; move it out of .* to "
                                         r"resume the rest, or use --overwrite to discard all 2 part files"):
        run_sweep(cfg, out, jobs=1, progress=False)
    assert len(parts(out)) == 2
    # rank and plot cannot tell whose the parts are either: they name the mix
    with pytest.raises(ResultsError, match=r"part files hold results of 2 different configs and its _manifest.json "
                                           r"cannot tell which"):
        read_results(out)
    r = CliRunner().invoke(main, ["rank", str(out)])
    assert r.exit_code == 2 and "2 different configs" in r.output and r.output.count("\n") == 1, r.output


# --------------------------------------------------------------------------- (9) temp names
def test_a_part_being_written_matches_no_parquet_glob(cfg, tmp_path, monkeypatch):
    real = store_mod.pq.write_table
    seen = []

    def write_table(table, where, *a, **k):
        real(table, where, *a, **k)
        here = os.listdir(Path(where).parent)  # what `SELECT … FROM 'dir/*.parquet'` would see now
        seen.append((Path(where).name, [n for n in fnmatch.filter(here, "*.parquet") if not n.startswith("part-")]))

    monkeypatch.setattr(store_mod.pq, "write_table", write_table)
    out = tmp_path / "t.parquet"
    run_sweep(cfg, out, jobs=1, limit=1, progress=False)
    assert seen, "no part written"
    for name, matched in seen:
        assert name.startswith(f".tmp-{os.getpid()}-part-") and name.endswith(".partial"), name
        assert matched == [], matched
    assert not list(out.glob(".tmp-*"))


def test_leftover_temp_files_of_both_namings_are_removed_on_open(cfg, tmp_path):
    out = tmp_path / "t.parquet"
    run_sweep(cfg, out, jobs=1, limit=1, progress=False)
    old = out / ".tmp-999999-part-0123456789abcdef.parquet"
    new = out / ".tmp-999999-part-0123456789abcdef.parquet.partial"
    for p in (old, new):
        p.write_bytes(b"PAR1 half a file")
    st = ResultStore(out)
    st.open(json.loads((out / MANIFEST).read_text()))
    st.close()
    assert not old.exists() and not new.exists()
    assert len(parts(out)) == 1
