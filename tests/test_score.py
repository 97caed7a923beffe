"""``handopt score``: one design's rows equal a sweep's, whatever -j; bad input."""
import json
import subprocess
import sys

import pandas as pd
from conftest import TINY

from handopt.config import load_config
from handopt.score import design_summary, score_design


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "handopt", *args], capture_output=True, text=True, timeout=300)


def test_score_rows_equal_the_sweep_rows(tiny_serial):
    swept = pd.read_parquet(tiny_serial)
    cfg = load_config(TINY)
    did = swept["design_id"].iloc[0]
    for jobs in (1, 2):
        rows = score_design(did, cfg, jobs=jobs)
        want = swept[swept["design_id"] == did].sort_values("object").reset_index(drop=True)
        got = rows.sort_values("object").reset_index(drop=True)
        cols = [c for c in want.columns if c != "eval_seconds"]
        pd.testing.assert_frame_equal(got[cols], want[cols], check_dtype=False, rtol=1e-9, atol=1e-12)
    summary = design_summary(rows)
    assert summary["design_id"] == did and "H_norm" not in summary
    assert abs(summary["H"] - want["manipulability"].mean()) < 1e-15


def test_score_cli_json_and_bad_input():
    d = json.dumps({"topology": "RR", "palm": 0.06, "d": [0.05, 0.04], "phi": [0, 0]})
    ok = _cli("score", "--design", d, "--config", str(TINY), "--format", "json")
    assert ok.returncode == 0, ok.stderr
    out = json.loads(ok.stdout)
    objs = load_config(TINY).objects
    assert [r["object"] for r in out["objects"]] == [o.key for o in objs]
    assert out["summary"]["n_objects"] == len(objs)
    for args, words in ((("--design", d, "--objects", "T3,T77"), "--objects: unknown built-in object 'T77'"),
                        (("--design", d, "--objects", "T3,T3"), "more than once"),
                        (("--design", '{"topology": "RR"}'), "d needs 2 values"),
                        (("--design", d, "-j", "0"), "-j")):
        r = _cli("score", *args)
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)
