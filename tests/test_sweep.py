"""End to end: designs, sweep (parallel, resume, errors), rank, inspect (docs/model.md §8)."""
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from handopt.cli.main import main
from handopt.config import load_config
from handopt.sweep.results import read_results
from handopt.sweep.runner import run_sweep
from handopt.sweep.sampling import sample_designs

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"
FRACTAL = ROOT / "configs" / "fractal.yaml"
METRIC_COLS = ["manipulability", "manipulability_free", "manipulability_caged", "cageable_fraction",
               "feasible_fraction", "max_radius"]


def handopt(*args, **kw):
    return subprocess.run([sys.executable, "-m", "handopt", *map(str, args)], capture_output=True,
                          text=True, cwd=kw.pop("cwd", ROOT), timeout=kw.pop("timeout", 600), **kw)


def comparable(df):
    return df.drop(columns=["eval_seconds"]).sort_values(["design_id", "object"]).reset_index(drop=True)


def test_modelw_has_6250_unique_designs_over_14_topologies():
    ds = sample_designs(load_config(ROOT / "configs" / "modelw.yaml"))
    assert len(ds) == 6250
    assert len({d.design_id for d in ds}) == 6250
    assert len({d.topology for d in ds}) == 14
    r = CliRunner().invoke(main, ["designs", str(ROOT / "configs" / "modelw.yaml"), "--format", "json"])
    assert r.exit_code == 0
    info = json.loads(r.output)
    assert info["total"] == 6250 and len(info["per_topology"]) == 14
    # 1250 finger geometries in proportion to the parameter count (d and φ per joint, so
    # 2, 4 or 6), by largest remainder, each with the five palm widths (docs/model.md §8)
    topos = [t["topology"] for t in info["per_topology"]]
    exact = [1250 * 2 * len(t) / sum(2 * len(u) for u in topos) for t in topos]
    share = [math.floor(e) for e in exact]
    for i in sorted(range(len(topos)), key=lambda i: -(exact[i] - share[i]))[:1250 - sum(share)]:
        share[i] += 1
    assert {t["topology"]: t["designs"] for t in info["per_topology"]} == {t: 5 * n for t, n in zip(topos, share)}
    assert share[:2] == [37, 37] and share[-1] == 110
    fingers = {}
    for d in ds:
        key = (d.topology,) + tuple(v for n, v in sorted(d.params.items()) if n != "palm")
        fingers.setdefault(key, set()).add(round(d.params["palm"], 9))
    assert len(fingers) == 1250 and all(p == {0.04, 0.06, 0.08, 0.1, 0.12} for p in fingers.values())


def test_design_id_is_sha256_of_the_canonical_design():
    """docs/model.md §1: the first 16 hex digits of SHA-256 of the canonical JSON of family,
    topology, parameters rounded to 1e-6 and the model-affecting config."""
    import hashlib

    cfg = load_config(TINY)
    d = sample_designs(cfg)[0]
    payload = {"family": d.family, "topology": d.topology,
               "params": {k: round(v, 6) + 0.0 for k, v in sorted(d.params.items())},
               "model": {**cfg.model_settings(), "family": "serial"}}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    assert d.design_id == hashlib.sha256(text.encode()).hexdigest()[:16]
    # the model part: the resolution and the constants, which change every score
    assert set(cfg.model_settings()) == {"resolution", "constants"}
    assert cfg.model_settings()["resolution"]["joint_samples"] == 4


def test_design_ids_are_stable_and_model_dependent(tmp_path):
    a = [d.design_id for d in sample_designs(load_config(TINY))]
    assert a == [d.design_id for d in sample_designs(load_config(TINY))]
    changed = tmp_path / "c.yaml"
    changed.write_text(TINY.read_text().replace("commands: 12", "commands: 14"))
    b = [d.design_id for d in sample_designs(load_config(changed))]
    assert set(a).isdisjoint(b)


def test_sweep_rows_and_parquet_layout(tiny_serial):
    df = pd.read_parquet(tiny_serial)
    assert len(df) == 12
    assert set(df["object"]) == {"T1", "T3"}
    for col in ["design_id", "family", "topology", "palm", "d_1", "phi_1", "valid", "error", "eval_seconds",
                *METRIC_COLS]:
        assert col in df.columns
    assert (df["error"] == "").all()
    assert np.isfinite(df[METRIC_COLS].to_numpy()).all()
    manifest = json.loads((tiny_serial / "_manifest.json").read_text())
    assert manifest["config_hash"] == load_config(TINY).hash()
    assert manifest["seed"] == 7 and manifest["handopt_version"]
    assert not list(Path(tiny_serial).glob(".tmp-*")) and not (Path(tiny_serial) / "_lock").exists()


def test_parallel_equals_serial(tiny_serial, tmp_path):
    out = tmp_path / "j2.parquet"
    s = run_sweep(load_config(TINY), out, jobs=2, progress=False)
    assert s.done == 12
    pd.testing.assert_frame_equal(comparable(read_results(out)), comparable(read_results(tiny_serial)))


def test_resume_skips_finished_pairs(tiny_serial, tmp_path):
    out = tmp_path / "lim.parquet"
    s1 = run_sweep(load_config(TINY), out, jobs=1, limit=2, progress=False)
    assert s1.done == 4
    s2 = run_sweep(load_config(TINY), out, jobs=1, progress=False)
    assert s2.skipped == 4 and s2.done == 8
    pd.testing.assert_frame_equal(comparable(read_results(out)), comparable(read_results(tiny_serial)))


def test_killed_sweep_resumes_to_identical_results(tiny_serial, tmp_path):
    out = tmp_path / "killed.parquet"
    proc = subprocess.Popen([sys.executable, "-m", "handopt", "sweep", str(TINY), "-o", str(out), "-j", "1"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and len(list(out.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    parts = list(out.glob("part-*.parquet"))
    assert 2 <= len(parts) < 6, "the kill should land part-way"
    r = handopt("sweep", TINY, "-o", out, "-j", "1")
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stderr
    pd.testing.assert_frame_equal(comparable(read_results(out)), comparable(read_results(tiny_serial)))


def test_other_config_into_same_output_is_refused(tiny_serial, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(TINY.read_text().replace("seed: 7", "seed: 8"))
    r = handopt("sweep", other, "-o", tiny_serial)
    assert r.returncode == 2
    assert "different config" in r.stderr and "--overwrite" in r.stderr
    assert "Traceback" not in r.stderr


def test_failing_evaluation_is_recorded_and_exit_code_1(tmp_path, monkeypatch):
    from handopt.families.registry import get

    serial = get("serial")
    real = serial.evaluate

    def flaky(designs, shape, st, prepared=None):
        # a group with an RR design raises, so the task falls back to one design at a
        # time, and the RR design alone raises again: its rows record the error
        if any(d.topology == "RR" for d in designs):
            raise RuntimeError("boom")
        return real(designs, shape, st, prepared)

    monkeypatch.setattr(serial, "evaluate", flaky)
    out = tmp_path / "err.parquet"
    r = CliRunner().invoke(main, ["sweep", str(TINY), "-o", str(out), "-j", "1", "--no-progress"])
    assert r.exit_code == 1
    df = read_results(out)
    bad = df[df["topology"] == "RR"]
    assert len(bad) == 4 and bad["error"].str.contains("RuntimeError: boom").all()
    assert (~bad["valid"]).all() and bad["manipulability"].isna().all()
    assert (df[df["topology"] != "RR"]["error"] == "").all()


def test_rank_aggregates_per_design(tiny_serial):
    df = read_results(tiny_serial)
    r = CliRunner().invoke(main, ["rank", str(tiny_serial), "--format", "json", "--top", "100"])
    assert r.exit_code == 0, r.output
    ranked = json.loads(r.output)
    assert len(ranked) == 6
    H = df.groupby("design_id")["manipulability"].mean()
    for row in ranked:
        assert row["H"] == pytest.approx(H[row["design_id"]], abs=1e-12)
        assert 0.0 <= row["H_norm"] <= 1.0
    assert [row["H"] for row in ranked] == sorted((row["H"] for row in ranked), reverse=True)
    r = CliRunner().invoke(main, ["rank", str(tiny_serial), "--by-topology", "--format", "csv"])
    summary = pd.read_csv(__import__("io").StringIO(r.output))
    assert set(summary["topology"]) == {"R", "RR", "RRR"} and (summary["count"] == 2).all()
    r = CliRunner().invoke(main, ["rank", str(tiny_serial), "--topology", "RRR", "--format", "json"])
    assert {row["topology"] for row in json.loads(r.output)} == {"RRR"}
    by_rr = json.loads(CliRunner().invoke(main, ["rank", str(tiny_serial), "--topology", "rr", "--format",
                                                 "json"]).output)
    assert {row["topology"] for row in by_rr} == {"RR"} and len(by_rr) == 2
    # H_norm is against the best design of all the results, not of the filtered ones
    full = {row["design_id"]: row["H_norm"] for row in ranked}
    assert all(row["H_norm"] == full[row["design_id"]] for row in by_rr)
    # a filter that matches nothing is an error that says what there is, not an empty table
    r = CliRunner().invoke(main, ["rank", str(tiny_serial), "--topology", "RRX"])
    assert r.exit_code == 2 and "--topology RRX: no such designs" in r.output and "(have: R, RR, RRR)" in r.output
    r = CliRunner().invoke(main, ["rank", str(tiny_serial), "--family", "fractal"])
    assert r.exit_code == 2 and "no fractal designs" in r.output


def test_inspect_matches_the_sweep_grid(tiny_serial):
    """At a node of the sweep's pose grid, inspect reports the very energy, wrench, cage
    status and radius the sweep's scores were computed from."""
    from handopt.families.serial.ball import ball_radius
    from handopt.families.serial.design import design_from_params as serial_design_from_params
    from handopt.families.serial.evaluate import evaluate_serial, field_for
    from handopt.families.serial.fields import finger_model
    from handopt.families.serial.grids import command_seed, pose_grid, sample_commands
    from handopt.objects import builtin
    from handopt.sweep.tasks import settings_from_config

    cfg = load_config(TINY)
    st = settings_from_config(cfg)["serial"]
    res, const = st.resolution, st.constants
    df = read_results(tiny_serial)
    row = df[(df["topology"] == "RRR") & (df["object"] == "T3")].sort_values("palm").iloc[0]  # 60 mm palm
    sd = serial_design_from_params("RRR", {c: row[c] for c in ("palm", "d_1", "d_2", "d_3", "phi_1", "phi_2",
                                                               "phi_3")})
    shape = builtin("T3")
    # the sweep's field: its grid (not anchored) and its commands, plus the closed one
    fm = finger_model(sd, const, res.joint_samples)
    sampled = sample_commands(fm.grid.is_prismatic, res.joint_samples, res.commands, res.symmetric_fraction,
                              command_seed(st.seed, row["design_id"]))
    grid = pose_grid(res, shape.symmetry_order)
    ev = field_for(sd, shape, res, const, st.seed, row["design_id"], grid=grid,
                   commands=np.vstack([sampled, [[0, 0]]]))  # node 0: every R joint at θ_min
    score = evaluate_serial(sd, shape, res, const, seed=st.seed, design_id=row["design_id"])
    assert score["manipulability"] == pytest.approx(row["manipulability"], abs=1e-12)
    i, j = int(np.argmin(np.abs(grid.xs - 0.0))), int(np.argmin(np.abs(grid.ys - 0.06)))
    assert abs(grid.xs[i]) < 1e-12 and abs(grid.ys[j] - 0.06) < 1e-12 and grid.thetas[0] == 0.0

    design = json.dumps({"topology": "RRR", "palm": row["palm"], "d": [row["d_1"], row["d_2"], row["d_3"]],
                         "phi": [row["phi_1"], row["phi_2"], row["phi_3"]]})
    r = CliRunner().invoke(main, ["inspect", "--design", design, "--object", "T3", "--pose", "0", "60 mm", "0",
                                  "--command", '{"left": [-1.5, -1.5, -1.5], "right": [-1.5, -1.5, -1.5]}',
                                  "--config", str(TINY)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["design_id"] == row["design_id"]
    assert out["command_used"]["left"] == pytest.approx([cfg.constants.theta_min] * 3)
    assert out["feasible"] is True
    E = ev.field.E[-1, i, j, 0]
    assert out["energy"] == pytest.approx(E, abs=1e-12) and E > 0
    fingers = out["fingers"]
    assert out["energy"] == pytest.approx(fingers["left"]["energy"] + fingers["right"]["energy"], abs=1e-12)
    assert out["wrench"] == pytest.approx(ev.W[-1, i, j, 0].tolist(), abs=1e-12)
    assert out["cage_depth"] == pytest.approx(ev.B[-1, i, j, 0] - E, abs=1e-12)
    assert out["caged"] == bool(ev.caged[-1, i, j, 0])
    assert out["cageable"] is True and ev.caged[:-1, i, j, 0].any()
    # the radius is that of every node pair (the Minkowski sum of the fingers' sets), so at
    # least the sampled pairs' (a subset)
    from handopt.families.serial.minkowski import explicit_minkowski_radius
    from handopt.families.serial.wrench_sets import pose_indices_of_tests

    s = ev.sets

    def radius_at(p):
        return explicit_minkowski_radius(s.left[s.off_left[p]:s.off_left[p + 1]],
                                         s.right[s.off_right[p]:s.off_right[p + 1]])

    tidx = pose_indices_of_tests(grid)
    p = int(np.flatnonzero(tidx == (i * len(grid.ys) + j) * len(grid.thetas))[0])
    assert out["radius"] == pytest.approx(radius_at(p), rel=1e-7, abs=1e-12)
    assert out["radius"] >= ball_radius(ev.W[:-1, i, j, 0]) - 1e-12
    # and at the test pose of largest radius (so a non-zero one is compared)
    radii = [radius_at(q) for q in range(len(tidx))]
    best = int(np.argmax(radii))
    x, y, th = grid.poses()[tidx[best]]
    r = CliRunner().invoke(main, ["inspect", "--design", design, "--object", "T3", "--pose", str(x), str(y), str(th),
                                  "--command", "closed", "--config", str(TINY)])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["radius"] == pytest.approx(radii[best], rel=1e-7) and radii[best] > 0
    # an off-grid pose works too
    r = CliRunner().invoke(main, ["inspect", "--design", design, "--object", "T1", "--pose", "3 mm", "71.5 mm", "0",
                                  "--command", '{"left": [0, 0, 0], "right": [0, 0, 0]}', "--config", str(TINY)])
    assert r.exit_code == 0, r.output
    assert len(json.loads(r.output)["pose"]) == 3


def test_coarse_orientation_grid_keeps_torques(tmp_path):
    """Exact gradients need no θ neighbours: with one or two orientations per symmetry
    period (T3 at 45°: two) the torques and the scores stay (revision 1 had every torque
    0 there, and warned). The sweep runs without a warning."""
    import math

    from handopt.config import Constants, Resolution
    from handopt.families.serial.design import SerialDesign
    from handopt.families.serial.evaluate import evaluate_serial
    from handopt.objects import builtin

    path = tmp_path / "c.yaml"
    path.write_text(TINY.read_text().replace("objects: [T1, T3]", "objects: [T1, T3, T6]")
                    .replace("angle_step: 30 deg", "angle_step: 45 deg"))
    logged = []
    run_sweep(load_config(path), tmp_path / "out", jobs=1, limit=1, progress=False, log=logged.append)
    assert not any("warning" in m for m in logged)
    d = SerialDesign("RRR", 0.08, (0.045, 0.04, 0.035), (0.0, -0.3, -0.3))
    scores = {}
    for step in (45, 30):
        res = Resolution(joint_samples=5, pose_step=0.02, angle_step=math.radians(step), commands=24)
        scores[step] = evaluate_serial(d, builtin("T3"), res, Constants(), seed=1, design_id="x")
    assert scores[45]["manipulability_free"] > 0.2 * scores[30]["manipulability_free"] > 0


def test_an_output_directory_of_other_files_is_refused(tmp_path):
    """An existing directory with files and no manifest (`-o .`, a typo): a sweep wrote
    into it and removed its part-*.parquet; now refused unless --overwrite."""
    from handopt.sweep.store import MANIFEST, ResultStore, StoreError

    manifest = {"config_hash": "abc", "model_revision": {}}
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    (other / "part-1.parquet").write_text("not ours")
    with pytest.raises(StoreError, match=r"holds other files \(notes.txt, part-1.parquet\) and no _manifest"):
        ResultStore(other).open(manifest)
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt", "part-1.parquet"]  # untouched, no lock left
    empty = tmp_path / "empty"
    empty.mkdir()
    for path, kw in ((empty, {}), (other, {"overwrite": True})):
        st = ResultStore(path)
        st.open(manifest, **kw)
        st.close()
        assert (path / MANIFEST).exists()
    assert sorted(p.name for p in other.iterdir()) == [MANIFEST, "notes.txt"]
    st = ResultStore(other)  # now a results directory: reopened without --overwrite
    st.open(manifest)
    st.close()
    r = CliRunner().invoke(main, ["sweep", str(ROOT / "configs" / "smoke.yaml"), "-o", ""])
    assert r.exit_code == 2 and "-o/--output: expected the path of a results directory" in r.output
