"""Fixtures shared by the end-to-end test modules."""
from pathlib import Path

import pytest

from handopt.config import load_config
from handopt.sweep.runner import run_sweep

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"


@pytest.fixture(scope="session")
def tiny_serial(tmp_path_factory):
    """A whole sweep of tests/data/tiny.yaml (6 designs x 2 objects, one worker), read only."""
    out = tmp_path_factory.mktemp("serial") / "r.parquet"
    s = run_sweep(load_config(TINY), out, jobs=1, progress=False)
    assert s.done == 12 and s.errors == 0
    return out
