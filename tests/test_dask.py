"""`handopt sweep --backend dask` against a local Dask cluster: same rows as loky (§8)."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

from conftest import PLUGINS, fault_env

from handopt.config import load_config  # noqa: E402
from handopt.sweep.results import read_results  # noqa: E402
from handopt.sweep.runner import run_sweep  # noqa: E402
from handopt.sweep.sampling import sample_designs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny_one_palm.yaml"  # one design per task
VICTIM = sample_designs(load_config(TINY))[2].design_id


def comparable(df):
    return df.drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)


def handopt(*args, env=None):
    return subprocess.run([sys.executable, "-m", "handopt", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300, env=env)


def local_cluster():
    # ":0": a free port (None means the default 8787, taken when two clusters overlap)
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                    dashboard_address=":0")


@pytest.fixture(scope="module")
def cluster():
    with local_cluster() as c:
        yield c


@pytest.fixture
def killer_cluster(monkeypatch):
    # Its workers (and those the nannies restart) inherit the environment that loads the
    # fault plugin, which makes a worker die on VICTIM; the CLI never runs tasks on dask.
    # allowed-failures 0: the scheduler gives up on the culprit at its first death (the
    # default, 3, only makes the test slower: each death restarts a worker).
    import dask

    for key, value in fault_env({}, kill=VICTIM, foreign_workers=True).items():
        monkeypatch.setenv(key, value)
    # the nannies start their workers with this process's sys.path, not PYTHONPATH's
    monkeypatch.syspath_prepend(str(PLUGINS))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), local_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def loky_tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("loky") / "r.parquet"
    s = run_sweep(load_config(TINY), out, jobs=2, progress=False)
    assert s.done == 12 and s.errors == 0
    return comparable(read_results(out))


def test_dask_backend_gives_the_loky_results(cluster, loky_tiny, tmp_path):
    out = tmp_path / "dask.parquet"
    r = handopt("sweep", TINY, "-o", out, "--backend", "dask", "--scheduler", cluster.scheduler_address,
                "-j", "4", "--limit", "2", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "-j is ignored" in r.stderr and "Traceback" not in r.stderr
    # resume the rest through DASK_SCHEDULER_ADDRESS (no --scheduler)
    env = dict(os.environ, DASK_SCHEDULER_ADDRESS=cluster.scheduler_address)
    r = handopt("sweep", TINY, "-o", out, "--backend", "dask", "--no-progress", env=env)
    assert r.returncode == 0, r.stderr
    assert "resuming: 4 of 12" in r.stderr
    pd.testing.assert_frame_equal(comparable(read_results(out)), loky_tiny)


def test_dask_scheduler_file(cluster, loky_tiny, tmp_path):
    import json

    sf = tmp_path / "scheduler.json"  # the part of `dask scheduler --scheduler-file` a client reads
    sf.write_text(json.dumps({"address": cluster.scheduler_address}))
    out = tmp_path / "sf.parquet"
    r = handopt("sweep", TINY, "-o", out, "--backend", "dask", "--scheduler-file", sf, "--limit", "1",
                "--no-progress")
    assert r.returncode == 0, r.stderr
    got = comparable(read_results(out))
    assert len(got) == 2
    pd.testing.assert_frame_equal(got, loky_tiny[loky_tiny["design_id"].isin(got["design_id"])].reset_index(drop=True))


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")
    r = handopt("sweep", TINY, "-o", tmp_path / "u.parquet", "--backend", "dask", "--scheduler",
                "tcp://127.0.0.1:9", "--no-progress", env=env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("handopt: error: cannot connect to the dask scheduler at tcp://127.0.0.1:9")
    assert r.stderr.count("\n") == 1 and not (tmp_path / "u.parquet").exists()


@pytest.mark.parametrize("content, message", [
    ("{}", "holds no scheduler address (is the scheduler still starting?)"),
    ("", "not a scheduler file"),  # a scheduler still starting: this one hung for good
    ("not json", "not a scheduler file"),
    (None, "no such file"),
])
def test_a_bad_scheduler_file_or_address_is_one_line_without_a_client(tmp_path, content, message):
    from handopt.sweep.backends import BackendError, connect_dask

    sf = tmp_path / "scheduler.json"
    if content is not None:
        sf.write_text(content)
    with pytest.raises(BackendError, match="^" + re.escape(f"--scheduler-file {sf}: {message}")):
        connect_dask(scheduler_file=str(sf))
    with pytest.raises(BackendError, match=r"at foo:bar: invalid literal .* \(expected an address such as tcp://"):
        connect_dask("foo:bar")


def test_a_port_that_speaks_no_dask_is_refused_in_time():
    """A live TCP port that never answers the handshake (a dashboard's port, say): the
    client used to wait for ever, whatever its timeout."""
    import socket
    import threading
    import time

    from handopt.sweep.backends import BackendError, connect_dask

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(8)], daemon=True).start()
    t0 = time.monotonic()
    try:
        with pytest.raises(BackendError, match=r"no dask scheduler answered within 2 s \(is it the scheduler's"):
            connect_dask(f"tcp://127.0.0.1:{srv.getsockname()[1]}", timeout=2)
    finally:
        srv.close()
    assert time.monotonic() - t0 < 20


@pytest.mark.slow
def test_dask_worker_death_is_recorded_and_the_rest_is_unchanged(killer_cluster, loky_tiny, tmp_path):
    out = tmp_path / "death.parquet"
    r = handopt("sweep", TINY, "-o", out, "--backend", "dask", "--scheduler", killer_cluster.scheduler_address,
                "--no-progress")
    assert r.returncode == 1, r.stderr
    assert f"died again on design {VICTIM}" in r.stderr
    df = comparable(read_results(out))
    bad = df["design_id"] == VICTIM
    assert bad.sum() == 2 and df.loc[bad, "error"].str.contains("worker process died").all()
    pd.testing.assert_frame_equal(df[~bad].reset_index(drop=True),
                                  loky_tiny[~loky_tiny["design_id"].eq(VICTIM)].reset_index(drop=True))


def test_a_scheduler_address_where_nothing_listens_fails_at_once(tmp_path):
    """distributed retried a refused connect for its 30 s connect timeout."""
    import socket
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once closed: nothing listens there
    t0 = time.monotonic()
    r = handopt("sweep", TINY, "-o", tmp_path / "x.parquet", "--backend", "dask", "--scheduler",
                f"tcp://127.0.0.1:{port}", "--no-progress")
    assert r.returncode == 2 and "connection refused (nothing listens on 127.0.0.1" in r.stderr, r.stderr
    assert time.monotonic() - t0 < 20 and "Traceback" not in r.stderr
