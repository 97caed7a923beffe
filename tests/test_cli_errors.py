"""Broken configs exit 2 with one line naming file, line and key — no traceback (§8)."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

GOOD = """\
seed: 1
objects: [T1, T3]
resolution:
  joint_samples: 4
  pose_step: 20 mm
families:
  serial:
    topologies: [R, RR]
    count: 2
    palm: {values: [80 mm]}
"""

BROKEN = {
    "unknown key": (GOOD.replace("  joint_samples: 4", "  jont_samples: 4"), 4, "jont_samples"),
    "wrong type": (GOOD.replace("joint_samples: 4", "joint_samples: four"), 4, "joint_samples"),
    "negative length": (GOOD.replace("pose_step: 20 mm", "pose_step: -20 mm"), 5, "pose_step"),
    "unknown topology letter": (GOOD.replace("[R, RR]", "[R, RX]"), 8, "topologies"),
    "empty object list": (GOOD.replace("[T1, T3]", "[]"), 2, "objects"),
    "malformed YAML": (GOOD.replace("palm: {values: [80 mm]}", "palm: {values: [80 mm]"), 11, "malformed YAML"),
    "unknown object id": (GOOD.replace("[T1, T3]", "[T1, T33]"), 2, "objects"),
    "missing object file": (GOOD.replace("[T1, T3]", "[T1, {file: nowhere.yaml}]"), 2, "objects"),
    "duplicate key": (GOOD.replace("seed: 1\n", "seed: 1\nseed: 2\n"), 2, "seed"),
    "impossible range": (GOOD.replace("palm: {values: [80 mm]}", "palm: {values: [80 mm]}\n    d: {range: [60 mm, 20 mm]}"), 11, "d"),
    "python tag": (GOOD.replace("seed: 1", "seed: !!python/object/apply:os.system [echo hacked]"), 1, "seed"),
    "NaN value": (GOOD.replace("pose_step: 20 mm", "pose_step: .nan"), 5, "pose_step"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_config_exits_2_with_one_line(case, tmp_path):
    text, line, key = BROKEN[case]
    cfg = tmp_path / "broken.yaml"
    cfg.write_text(text)
    for cmd in (["designs", cfg], ["sweep", cfg, "-o", tmp_path / "out"]):
        r = subprocess.run([sys.executable, "-m", "handopt", *map(str, cmd)], capture_output=True,
                           text=True, cwd=tmp_path, timeout=120)
        assert r.returncode == 2, (case, r.stderr)
        msg = r.stderr.strip()
        assert "Traceback" not in r.stderr and "\n" not in msg, msg
        assert f"broken.yaml:{line}:" in msg, msg
        assert key in msg, msg
        assert "hacked" not in r.stdout
    assert not (tmp_path / "out").exists()


def test_good_config_is_accepted(tmp_path):
    cfg = tmp_path / "good.yaml"
    cfg.write_text(GOOD)
    r = subprocess.run([sys.executable, "-m", "handopt", "designs", str(cfg)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "total: 2 designs" in r.stdout


def test_usage_errors_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "handopt", "sweep", str(tmp_path / "missing.yaml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "missing.yaml" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "handopt", "rank", str(tmp_path / "none.parquet")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_broken_config_is_reported_before_the_kernels_load(tmp_path):
    """A mistyped config fails at once: the sweep machinery (numba kernels, pandas, the
    backends: seconds of imports) loads only after the config has been validated."""
    cfg = tmp_path / "broken.yaml"
    cfg.write_text(BROKEN["unknown key"][0])
    probe = ("import sys\nfrom handopt.cli.main import main\n"
             f"try:\n    main([{{cmd}}, {str(cfg)!r}], standalone_mode=True)\n"
             "except SystemExit as e:\n    code = e.code\n"
             "heavy = sorted(m for m in ('numba', 'pandas', 'handopt.sweep.runner', 'handopt.families.serial.evaluate') "
             "if m in sys.modules)\nprint(code, ','.join(heavy))\n")
    for cmd in ("'designs'", "'sweep'"):
        r = subprocess.run([sys.executable, "-c", probe.replace("{cmd}", cmd)], capture_output=True, text=True,
                           cwd=tmp_path, timeout=120)
        assert r.stdout.split() == ["2"], (cmd, r.stdout, r.stderr)
        assert "jont_samples" in r.stderr


@pytest.mark.parametrize("text, key", [
    ('{"family": "fractal", "n": 30}', "n"),  # unchecked, this tried to allocate 2**31 joints
    ('{"family": "fractal", "n": 0}', "n"),
    ('{"n": 2.5}', "n"),
    ('{"n": null}', "n"),
    ('{"family": "fractal", "depth": 3}', "depth"),
    ('{"family": "fractal", "k_s": -5}', "k_s"),
    ('{"family": "fractal", "F_a": 0}', "F_a"),
    ('{"family": "fractal", "d_w": "40 furlongs"}', "d_w"),
    ('{"family": "fractl"}', "family"),
])
def test_inline_fractal_design_is_checked_like_a_config(text, key):
    from handopt.inspection import InspectError, default_config, parse_design

    with pytest.raises(InspectError, match=rf"^--design: {key}: (expected|unknown key)"):
        parse_design(text, default_config())


def test_inline_fractal_design_takes_units_and_the_defaults():
    from handopt.inspection import default_config, parse_design

    d = parse_design('{"family": "fractal", "n": 2, "d_w": "30 mm", "theta_lim": "45 deg"}', default_config())
    assert d.topology == "n2" and d.params["d_w"] == pytest.approx(0.03) and d.params["d_p"] == 0.02
    assert d.params["theta_lim"] == pytest.approx(0.7853981633974483) and d.params["n"] == 2.0


def test_rank_and_plot_refuse_what_is_not_results_with_one_line(tmp_path):
    """A Parquet file of other columns, a part file of another version's columns, a file
    that is not Parquet: exit 2 naming the path once, not a KeyError traceback."""
    import pandas as pd
    from click.testing import CliRunner

    from handopt.cli.main import main
    from handopt.sweep.store import results_schema

    pd.DataFrame({"a": [1]}).to_parquet(tmp_path / "foreign.parquet")
    (tmp_path / "old.parquet").mkdir()
    row = {f.name: (0.0 if str(f.type) == "double" else True if str(f.type) == "bool" else "x") for f in results_schema(["serial"])}
    pd.DataFrame([row]).drop(columns=["eval_seconds"]).to_parquet(tmp_path / "old.parquet" / "part-0.parquet")
    (tmp_path / "garbled.parquet").write_text("not parquet")
    cases = {"foreign.parquet": "not a handopt results dataset: missing column(s) design_id",
             "old.parquet": "results of another handopt version (re-run the sweep into a new output): "
                            "missing column(s) eval_seconds",
             "garbled.parquet": "cannot read it as Parquet", "missing": "missing: no such results dataset"}
    for name, expected in cases.items():
        for args in (["rank", name], ["plot", "ranking", name, "-o", "x.png"]):
            r = CliRunner().invoke(main, [str(tmp_path / a) if a == name else a for a in args])
            assert r.exit_code == 2, (args, r.output)
            assert expected in r.output and r.output.count(name) == 1 and "Traceback" not in r.output, r.output


def test_a_design_id_without_its_config_says_so():
    from handopt.config import load_config
    from handopt.inspection import InspectError, parse_design
    from handopt.sweep.sampling import sample_designs

    with pytest.raises(InspectError, match="a design_id needs the --config it came from"):
        parse_design("1cdd86bd")
    smoke = load_config(ROOT / "configs" / "smoke.yaml")
    d = sample_designs(smoke)[0]
    assert parse_design(d.design_id[:10], smoke) == d
    with pytest.raises(InspectError, match="no designs of the config match"):
        parse_design("ffffffffff", smoke)
