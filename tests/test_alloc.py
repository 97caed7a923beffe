"""The allocator tuning of sweep workers (handopt.sweep.alloc): applied once, never over
an allocator policy the environment sets, and without effect on results."""
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from handopt.sweep.results import read_results

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"
PROBE = "import json; from handopt.sweep.alloc import tune_allocator as t; a = t(); print(json.dumps([a, t() is a]))"
GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"


def probe(**env):
    full = {k: v for k, v in os.environ.items() if not (k.startswith("MALLOC_") and k.endswith("_"))}
    for k in ("HANDOPT_MALLOC_TUNE", "GLIBC_TUNABLES"):
        full.pop(k, None)
    full.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=full, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(not GLIBC, reason="the settings exist in glibc only")
def test_settings_are_applied_once_per_process():
    applied, same = probe()
    assert applied == {"mmap_threshold": 32 * 2**20, "trim_threshold": 2**30, "top_pad": 256 * 2**20}
    assert same  # a second call returns the first call's record and sets nothing again


def test_an_environment_policy_or_the_switch_leaves_the_allocator_alone():
    assert probe(MALLOC_TRIM_THRESHOLD_="65536") == [{}, True]  # as Dask's nanny sets it
    assert probe(MALLOC_ARENA_MAX="2")[0] == ({"mmap_threshold": 32 * 2**20, "trim_threshold": 2**30,
                                                "top_pad": 256 * 2**20} if GLIBC else {})  # not a MALLOC_*_ variable
    assert probe(GLIBC_TUNABLES="glibc.malloc.trim_threshold=65536") == [{}, True]
    assert probe(HANDOPT_MALLOC_TUNE="0") == [{}, True]


def test_results_do_not_depend_on_the_tuning(tiny_serial, tmp_path):
    """tiny_serial ran in this process with the tuning; the same sweep without it."""
    out = tmp_path / "untuned.parquet"
    env = dict(os.environ, HANDOPT_MALLOC_TUNE="0")
    proc = subprocess.run([sys.executable, "-m", "handopt", "sweep", str(TINY), "-o", str(out), "-j", "1"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr

    def rows(p):
        return read_results(p).drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)

    pd.testing.assert_frame_equal(rows(out), rows(tiny_serial))
