"""A sweep that holds up: interrupts, dying workers, broken parts, a held lock, a full
disk, a resolution too big for memory (docs/model.md §8; the "Scale out and hold up" issue).

The config fuzz test (≥ 500 hostile YAML documents, tags included) is
tests/test_config.py::test_fuzz_loads_or_config_error.
"""
import errno
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from conftest import fault_env

from handopt.cli.main import main
from handopt.config import load_config, load_config_text
from handopt.sweep import store as store_mod
from handopt.sweep.memory import DEFAULT_MAX_MEMORY, MemoryLimitError, check_memory, estimate_memory, parse_size
from handopt.sweep.results import read_results
from handopt.sweep.runner import run_sweep
from handopt.sweep.sampling import sample_designs

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny_one_palm.yaml"  # one design per task


def comparable(df):
    return df.drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)


def sweep_proc(out, *extra, env=None):
    """The CLI in a subprocess, with SIGINT at its default (a background job may ignore it)."""
    return subprocess.Popen([sys.executable, "-m", "handopt", "sweep", str(TINY), "-o", str(out),
                             "--no-progress", *map(str, extra)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(pred, timeout=120):
    deadline = time.time() + timeout
    while not pred():
        if time.time() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.02)


def parts(out):
    return sorted(Path(out).glob("part-*.parquet"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "r.parquet"
    s = run_sweep(load_config(TINY), out, jobs=1, progress=False)
    assert s.done == 12 and s.errors == 0
    return comparable(read_results(out))


# --------------------------------------------------------------------------- interrupts
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_keeps_parts_stops_workers_and_resumes(reference, tmp_path, sig, code):
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "int.parquet"
    # each worker's tasks after its first wait, so the signal lands part-way for sure
    proc = sweep_proc(out, "-j", "2", env=fault_env(hold_after=1))
    wait_for(lambda: len(parts(out)) >= 1 or proc.poll() is not None)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    # an interrupt kills the workers (backends.shutdown_loky), and one killed while it
    # held a loky semaphore leaves loky's resource tracker warning that it unlinked it
    # (seen once in some 20 runs, under load): that process's lines only
    tracker = (r"^.*loky/backend/resource_tracker\.py:\d+: UserWarning: resource_tracker: .*\n"
               r"(\s+warnings\.warn\(.*\n?)?")
    ours = re.sub(tracker, "", err, flags=re.M)
    assert "Traceback" not in ours and "Warning" not in ours, err
    assert "finished results are kept. Resume with: handopt sweep" in err and str(out) in err
    assert not (out / "_lock").exists()
    kept = parts(out)
    assert 1 <= len(kept) < 6, "the signal should land part-way"
    for p in kept:  # every part present is complete
        assert pq.read_table(p).num_rows == 2
    assert not list(out.glob(".tmp-*"))
    # No worker (nor loky's resource tracker) outlives the sweep for long; a zombie
    # awaiting its reaper is dead.
    def gone(w):
        try:
            return w.status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    wait_for(lambda: all(gone(w) for w in workers), timeout=10)
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "-j", "2", "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "resuming" in r.output
    pd.testing.assert_frame_equal(comparable(read_results(out)), reference)


def test_one_signal_delivered_twice_still_stops_cleanly(tmp_path):
    """`timeout -s INT` (or a kill of the process group) delivers SIGINT to the sweep twice
    within microseconds: that is one interrupt, not an impatient second one."""
    out = tmp_path / "twice.parquet"
    proc = sweep_proc(out, "-j", "1")
    wait_for(lambda: len(parts(out)) >= 1 or proc.poll() is not None)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "finished results are kept. Resume with: handopt sweep" in err, err
    assert not (out / "_lock").exists()


# --------------------------------------------------------------------------- corrupt parts
@pytest.mark.parametrize("damage", ["truncate", "empty", "garble"])
def test_corrupt_part_is_reported_and_recomputed(reference, tmp_path, damage):
    out = tmp_path / "c.parquet"
    run_sweep(load_config(TINY), out, jobs=1, progress=False)
    victim = parts(out)[2]
    data = victim.read_bytes()
    if damage == "truncate":
        victim.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        victim.write_bytes(b"")
    else:  # intact footer, garbage in the column chunks
        victim.write_bytes(data[:4] + bytes(b ^ 0x5A for b in data[4:len(data) // 2]) + data[len(data) // 2:])
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "-j", "1", "--no-progress"])
    assert r.exit_code == 0, r.output
    assert f"corrupt part file {victim.name}" in r.output and "recomputed" in r.output
    assert "2 pairs evaluated, 10 already done" in r.output
    for p in parts(out):
        pq.read_table(p)
    pd.testing.assert_frame_equal(comparable(read_results(out)), reference)


# --------------------------------------------------------------------------- the lock
def test_second_sweep_on_the_same_output_is_refused(tmp_path):
    out = tmp_path / "l.parquet"
    first = sweep_proc(out, "-j", "1", "--limit", "3")
    try:
        wait_for(lambda: (out / "_lock").exists() or first.poll() is not None)
        assert first.poll() is None, "the first sweep ended before the second could start"
        r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--no-progress"])
        assert r.exit_code == 2, r.output
        holder = f"{first.pid}@{socket.gethostname()}"
        assert "being written by another sweep" in r.output and holder in r.output, r.output
        assert "Traceback" not in r.output and r.output.count("\n") == 1
    finally:
        _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err  # the refused sweep did not disturb the first
    assert len(read_results(out)) == 6 and not (out / "_lock").exists()


def test_stale_lock_of_a_dead_process_is_taken_over(reference, tmp_path):
    out = tmp_path / "s.parquet"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (out / "_lock").write_text(f"{dead.stdout.strip()}@{socket.gethostname()}")
    s = run_sweep(load_config(TINY), out, jobs=1, progress=False)
    assert s.done == 12
    assert not (out / "_lock").exists()


# --------------------------------------------------------------------------- full disk, no permission
def test_full_disk_is_one_line_exit_2_and_keeps_finished_parts(tmp_path, monkeypatch):
    real = store_mod.pq.write_table
    calls = []

    def write_table(table, where, *a, **k):
        calls.append(where)
        if len(calls) > 2:
            Path(where).write_bytes(b"PAR1 half a file")  # what a full disk leaves behind
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(table, where, *a, **k)

    monkeypatch.setattr(store_mod.pq, "write_table", write_table)
    out = tmp_path / "full.parquet"
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "-j", "1", "--no-progress"])
    assert r.exit_code == 2, r.output
    assert r.output.count("\n") == 1 and r.output.startswith("handopt: error: "), r.output
    assert "No space left on device" in r.output and "finished parts are kept" in r.output
    assert len(parts(out)) == 2 and all(pq.read_table(p).num_rows == 2 for p in parts(out))
    assert not list(out.glob(".tmp-*")) and not (out / "_lock").exists()


def test_full_disk_from_arrow_without_errno(tmp_path, monkeypatch):
    def write_table(table, where, *a, **k):
        raise OSError("[Errno 28] Error writing bytes to file. Detail: [errno 28] No space left on device")

    monkeypatch.setattr(store_mod.pq, "write_table", write_table)
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(tmp_path / "a.parquet"), "--no-progress"])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "No space left on device" in r.output, r.output


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through chmod 0o500")
def test_unwritable_output_directory(tmp_path):
    out = tmp_path / "ro.parquet"
    out.mkdir()
    out.chmod(0o500)
    try:
        r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--no-progress"])
    finally:
        out.chmod(0o700)
    assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
    assert "cannot write here: Permission denied" in r.output


def test_output_that_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(f), "--no-progress"])
    assert r.exit_code == 2 and "not a results directory" in r.output


# --------------------------------------------------------------------------- memory
def test_memory_estimate_is_sane():
    cfg = load_config(TINY)
    r = cfg.resolution
    nx = round((r.pose_box.x[1] - r.pose_box.x[0]) / r.pose_step) + 1
    ny = round((r.pose_box.y[1] - r.pose_box.y[0]) / r.pose_step) + 1
    cells = (r.commands + 2) * nx * ny * 12  # 30 deg -> 12 orientations for an asymmetric object
    est = estimate_memory(cfg)
    # ~8-12 float64 arrays over (commands + 2) x poses, on top of an idle worker's ~256 MiB
    assert 256 * 2**20 + 8 * 8 * cells <= est <= 256 * 2**20 + 8 * 16 * cells + 2**20
    finer = load_config_text(TINY.read_text().replace("pose_step: 20 mm", "pose_step: 10 mm"), str(TINY))
    nx2, ny2 = 2 * nx - 1, 2 * ny - 1  # half the step: the pose count grows with the area
    assert estimate_memory(finer) - 256 * 2**20 == pytest.approx(nx2 * ny2 / (nx * ny) * (est - 256 * 2**20), rel=0.05)
    assert estimate_memory(cfg) <= DEFAULT_MAX_MEMORY
    # modelw.yaml (the study) fits the default limit comfortably
    assert estimate_memory(load_config(ROOT / "configs" / "modelw.yaml")) < 2**30


@pytest.mark.parametrize("text,value", [("2GiB", 2 * 2**30), ("512 MiB", 512 * 2**20), ("4G", 4 * 2**30),
                                        ("1.5GB", 1_500_000_000), ("1000000", 1_000_000), ("none", None)])
def test_parse_size(text, value):
    assert parse_size(text) == value


@pytest.mark.parametrize("bad", ["lots", "-1GiB", "0", "2 GiB extra", "1e400", "i"])
def test_parse_size_rejects(bad):
    with pytest.raises(ValueError):
        parse_size(bad)


def test_resolution_over_the_memory_limit_is_refused_before_any_work(tmp_path, monkeypatch):
    out = tmp_path / "m.parquet"
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--max-memory", "64MiB"])
    assert r.exit_code == 2, r.output
    assert r.output.count("\n") == 1 and "needs about" in r.output and "over the limit of 64 MiB" in r.output
    assert "--max-memory" in r.output and not out.exists()
    monkeypatch.setenv("HANDOPT_MAX_MEMORY", "100MiB")
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out)])
    assert r.exit_code == 2 and "over the limit of 100 MiB" in r.output and not out.exists()
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "--max-memory", "lots"])
    assert r.exit_code == 2 and "--max-memory" in r.output


def test_hostile_resolution_is_refused_with_the_default_limit(tmp_path):
    huge = tmp_path / "huge.yaml"
    huge.write_text(TINY.read_text().replace("pose_step: 20 mm", "pose_step: 1 mm")
                    .replace("angle_step: 30 deg", "angle_step: 0.000001 deg").replace("commands: 12", "commands: 65536"))
    cfg = load_config(huge)
    with pytest.raises(MemoryLimitError, match="per worker"):
        check_memory(cfg, DEFAULT_MAX_MEMORY)
    r = CliRunner().invoke(main, ["sweep", str(huge), "-o", str(tmp_path / "h.parquet")])
    assert r.exit_code == 2 and "needs about" in r.output and "TiB" in r.output, r.output


# --------------------------------------------------------------------------- dying workers
def test_worker_killed_mid_task_is_retried_once_then_recorded_failed(reference, tmp_path):
    victim = sample_designs(load_config(TINY))[2].design_id
    out = tmp_path / "k.parquet"
    proc = sweep_proc(out, "-j", "2", env=fault_env(kill=victim))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    assert "a worker process died (exit code" in err and f"died again on design {victim}" in err, err
    assert "Traceback" not in err
    df = comparable(read_results(out))
    bad = df["design_id"] == victim
    assert bad.sum() == 2 and (~df.loc[bad, "valid"]).all()
    assert df.loc[bad, "error"].str.contains("worker process died").all()
    assert df.loc[bad, "manipulability"].isna().all()
    pd.testing.assert_frame_equal(df[~bad].reset_index(drop=True),
                                  reference[~reference["design_id"].eq(victim)].reset_index(drop=True))


# --------------------------------------------------------------------------- backend options
def test_dask_missing_is_one_line_exit_2(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(tmp_path / "d.parquet"), "--backend", "dask",
                                  "--scheduler", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2
    assert r.output == "handopt: error: the dask backend needs dask[distributed]: pip install 'handopt[dask]'\n"
    assert not (tmp_path / "d.parquet").exists()


@pytest.mark.parametrize("args,msg", [
    (["--scheduler", "tcp://127.0.0.1:1"], "need --backend dask"),
    (["--backend", "dask", "--scheduler", "tcp://h:1", "--scheduler-file", "f.json"], "not both"),
    (["--backend", "dask", "--scheduler-file", "/nonexistent/s.json"], "no such file"),
])
def test_backend_option_errors(tmp_path, monkeypatch, args, msg):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(tmp_path / "o.parquet"), *args])
    assert r.exit_code == 2 and msg in r.output and r.output.count("\n") == 1, r.output


def test_dask_without_a_scheduler_says_how(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(tmp_path / "o.parquet"), "--backend", "dask"])
    assert r.exit_code == 2 and "--scheduler tcp://HOST:PORT" in r.output and "DASK_SCHEDULER_ADDRESS" in r.output
