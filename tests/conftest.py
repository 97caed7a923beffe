"""Fixtures shared by the end-to-end test modules."""
import os
import shutil
import uuid
from pathlib import Path

import numpy as np
import pytest
from compile_check import shared_dir, warm_up

from handopt.config import load_config
from handopt.sweep.runner import run_sweep

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"
PLUGINS = Path(__file__).resolve().parent / "plugins"


def fault_env(base=None, kill: str | None = None, hold_after: int | None = None, foreign_workers=False) -> dict:
    """An environment whose handopt processes load the fault plugin
    (``tests/plugins/handopt_faults.py``): workers handed design ``kill`` die, and every
    task after the first ``hold_after`` of a process waits. ``foreign_workers``: the
    workers are not started by a handopt process (a Dask cluster's), so every process
    that loads the plugin counts as a worker."""
    env = dict(os.environ if base is None else base)
    env["HANDOPT_PLUGINS"] = "handopt_faults"
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(PLUGINS), env.get("PYTHONPATH", "")) if p)
    if kill is not None:
        env["HANDOPT_FAULT_KILL_DESIGN"] = kill
    if hold_after is not None:
        env["HANDOPT_FAULT_HOLD_AFTER"] = str(hold_after)
    if foreign_workers:
        env["HANDOPT_FAULT_PARENT"] = "-1"
    return env


def pytest_configure(config):
    """Under pytest-xdist, this (controlling) process names the test run, so that it can
    remove what the workers shared for the compile check (tests/compile_check.py)."""
    if not hasattr(config, "workerinput") and getattr(config.option, "numprocesses", None) \
            and getattr(config.option, "testrunuid", "") is None:
        config.option.testrunuid = uuid.uuid4().hex


def pytest_unconfigure(config):
    if not hasattr(config, "workerinput"):
        shutil.rmtree(shared_dir(getattr(config.option, "testrunuid", None)), ignore_errors=True)


def pytest_collection_modifyitems(session, config, items):
    """The compile check first, and on a cold kernel cache (a fresh checkout) its
    compile before any test: it fills the cache the rest of the session then loads from
    (tests/compile_check.py, tests/test_compile.py)."""
    first = [it for it in items if it.path.name == "test_compile.py"]
    if first:
        items[:] = first + [it for it in items if it not in first]
        warm_up()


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
