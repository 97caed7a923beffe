"""Fixtures shared by the end-to-end test modules."""
from pathlib import Path

import numpy as np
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


@pytest.fixture(scope="session")
def check_potential_derivatives():
    """``check(f, u, h, gtol)``: the gradient and Hessian of ``f(u, order)`` (a fractal
    potential's dict) at ``u`` against central differences of step ``h``, to ``gtol``
    and 1e-5 of the largest entry; returns f(u, 2)."""
    def check(f, u, h, gtol):
        r = f(u, 2)
        E = h * np.eye(u.size)
        gn = np.array([(f(u + e, 0)["U"] - f(u - e, 0)["U"]) / (2 * h) for e in E])
        Hn = np.stack([(f(u + e, 1)["grad"] - f(u - e, 1)["grad"]) / (2 * h) for e in E], axis=1)
        np.testing.assert_allclose(r["grad"], gn, atol=gtol * np.abs(gn).max())
        np.testing.assert_allclose(r["hess"], Hn, atol=1e-5 * np.abs(Hn).max())
        return r, Hn
    return check
