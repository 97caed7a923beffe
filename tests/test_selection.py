"""Design lists (``handopt sweep --designs``): matching across resolutions, identical rows,
resume to the whole study, and the errors a bad list gets."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import fault_env

from handopt.config import load_config
from handopt.sweep.results import read_results
from handopt.sweep.runner import run_sweep
from handopt.sweep.sampling import sample_designs
from handopt.sweep.selection import SelectionError, read_design_list, select_designs

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"


def _row(d):
    """A design's columns as a result row has them."""
    from handopt.families.base import design_record
    from handopt.families.registry import get

    return design_record(d, get(d.family))


def handopt(*args):
    return subprocess.run([sys.executable, "-m", "handopt", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, timeout=600)


def comparable(df):
    return df.drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)


def coarser(tmp_path, **resolution):
    """tiny.yaml with another resolution: the same designs under other design ids."""
    raw = yaml.safe_load(TINY.read_text())
    raw["resolution"].update(resolution)
    p = tmp_path / "coarser.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_a_list_from_another_resolution_selects_by_parameters(tmp_path):
    fine = sample_designs(load_config(TINY))
    coarse = sample_designs(load_config(coarser(tmp_path, commands=6, joint_samples=3)))
    assert {d.design_id for d in fine}.isdisjoint(d.design_id for d in coarse)
    picked = [coarse[1], coarse[4], coarse[4]]  # a repeat is one design
    table = pd.DataFrame([_row(d) for d in picked])
    table.to_csv(tmp_path / "list.csv", index=False)
    got = select_designs(fine, read_design_list(tmp_path / "list.csv")[0])
    assert [d.params for d in got] == [coarse[1].params, coarse[4].params]
    assert [d.design_id for d in got] == [fine[1].design_id, fine[4].design_id]  # the config's order
    # design ids alone match only the config they came from
    by_id = pd.DataFrame({"design_id": [fine[2].design_id]})
    assert [d.design_id for d in select_designs(fine, by_id)] == [fine[2].design_id]
    with pytest.raises(SelectionError, match="design ids depend on the resolution"):
        select_designs(fine, pd.DataFrame({"design_id": [coarse[2].design_id]}))


def test_a_parameter_off_by_more_than_the_rounding_does_not_match(tmp_path):
    designs = sample_designs(load_config(TINY))
    row = _row(designs[3])
    near = dict(row, d_1=row["d_1"] + 9e-7, phi_2=row["phi_2"] - 9e-7)  # within the tolerance
    assert [d.design_id for d in select_designs(designs, pd.DataFrame([near]))] == [designs[3].design_id]
    off = dict(row, d_1=row["d_1"] + 2e-6)
    with pytest.raises(SelectionError, match=r"row 0: serial RR \(.*\) is not a design of this config \(1 of 1"):
        select_designs(designs, pd.DataFrame([off]))


def test_a_listed_sweep_writes_the_whole_studys_rows_and_resumes_to_it(tiny_serial, tmp_path):
    """The rows of a --designs sweep are the full sweep's for those designs, and a re-run
    without the list completes the same dataset."""
    ranked = handopt("rank", tiny_serial, "--top", "2", "--format", "csv")
    assert ranked.returncode == 0, ranked.stderr
    (tmp_path / "top.csv").write_text(ranked.stdout)
    top_ids = pd.read_csv(tmp_path / "top.csv")["design_id"].tolist()
    out = tmp_path / "listed.parquet"
    r = handopt("sweep", TINY, "-o", out, "--designs", tmp_path / "top.csv", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "--designs" in r.stderr and "2 of 6 designs" in r.stderr
    full = comparable(read_results(tiny_serial))
    listed = comparable(read_results(out))
    assert sorted(listed["design_id"].unique()) == sorted(top_ids)
    pd.testing.assert_frame_equal(listed, full[full["design_id"].isin(top_ids)].reset_index(drop=True))
    s = run_sweep(load_config(TINY), out, jobs=1, progress=False)
    assert s.skipped == 4 and s.done == 8
    pd.testing.assert_frame_equal(comparable(read_results(out)), full)


def test_a_results_dataset_and_rank_json_are_lists_too(tiny_serial, tmp_path):
    designs = sample_designs(load_config(TINY))
    table, _ = read_design_list(tiny_serial)
    assert len(select_designs(designs, table)) == 6
    ranked = handopt("rank", tiny_serial, "--top", "3", "--format", "json")
    (tmp_path / "top.json").write_text(ranked.stdout)
    want = [rec["design_id"] for rec in json.loads(ranked.stdout)]
    table, first = read_design_list(tmp_path / "top.json")
    assert sorted(d.design_id for d in select_designs(designs, table, "x", first)) == sorted(want)


@pytest.mark.parametrize("text, message", [
    ("topology,palm,d_1,phi_1\nR,0.06,0.5,0.1\n", r"line 2: serial R \(palm=0.06, d_1=0.5, phi_1=0.1\) is not a design"),
    ("topology,palm,d_1\nR,0.06,0.03\n", r"line 2: no value for phi_1, which serial R designs have"),
    ("topology,palm,d_1,phi_1\nR,0.06,abc,0.1\n", r"line 2: d_1 = 'abc' is not a number"),
    ("family,topology\nserial,PPP\n", r"line 2: serial PPP is not a design of this config"),
    ("name,value\nx,1\n", r"needs a topology column .* or a design_id column; have: name, value"),
    ("topology,palm\n", r"the list names no designs"),
])
def test_bad_lists_are_refused_with_file_and_line(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    r = handopt("sweep", TINY, "-o", tmp_path / "out.parquet", "--designs", p)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"handopt: error: --designs {p}: ")
    assert re.search(message, r.stderr), r.stderr
    assert not (tmp_path / "out.parquet").exists()


def test_a_missing_list_is_refused(tmp_path):
    r = handopt("sweep", TINY, "-o", tmp_path / "out.parquet", "--designs", tmp_path / "nope.csv")
    assert r.returncode == 2 and "nope.csv: no such file" in r.stderr


def test_an_interrupted_listed_sweep_says_how_to_resume_with_its_list(tiny_serial, tmp_path):
    import shlex
    import signal
    import time

    listed = tmp_path / "all.csv"
    designs = sample_designs(load_config(TINY))
    pd.DataFrame([_row(d) for d in designs][1:]).to_csv(listed, index=False)
    out = tmp_path / "int.parquet"
    # the tasks after the first wait, so the signal finds the sweep running (a 10-pair
    # sweep can otherwise finish between the first part and the signal)
    env = fault_env(hold_after=1)
    proc = subprocess.Popen([sys.executable, "-m", "handopt", "sweep", str(TINY), "-o", str(out), "-j", "1",
                             "--designs", str(listed), "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 300
    while not list(out.glob("part-*.parquet")) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    again = shlex.split(err.split("Resume with: ", 1)[1].splitlines()[0])
    assert again[again.index("--designs") + 1] == str(listed)
    r = subprocess.run([sys.executable, "-m", "handopt", *again[1:], "--no-progress"], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    full = comparable(read_results(tiny_serial))
    want = full[full["design_id"] != designs[0].design_id].reset_index(drop=True)
    pd.testing.assert_frame_equal(comparable(read_results(out)), want)


def test_fractal_designs_match_through_json_rounding():
    """Fractal parameters span 1e-3 (k_s) to 1e6 (k_c): a 15-digit JSON of them still
    matches, by a tolerance relative above 1."""
    designs = sample_designs(load_config(ROOT / "configs" / "fractal.yaml"))
    rows = [dict(_row(d), k_c=_row(d)["k_c"] * (1 + 3e-13), k_s=_row(d)["k_s"] + 3e-16) for d in designs[1:3]]
    assert [d.design_id for d in select_designs(designs, pd.DataFrame(rows))] == [d.design_id for d in designs[1:3]]
    far = [dict(_row(designs[1]), k_c=_row(designs[1])["k_c"] * (1 + 1e-5))]
    with pytest.raises(SelectionError, match=r"fractal n\d .*k_c=.* is not a design of this config"):
        select_designs(designs, pd.DataFrame(far))
