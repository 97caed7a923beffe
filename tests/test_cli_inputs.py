"""What a new user types: every option bounded, poses inside the pose box, notes for what
is taken otherwise than given, one-line errors in one style (the new-user review's
findings 7, 8, 11 and 12)."""
import json
import math
import types
from pathlib import Path

import pytest
from click.testing import CliRunner

from handopt.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"
RR = json.dumps({"topology": "RR", "palm": 0.06, "d": [0.05, 0.045], "phi": [-0.2, 0.4]})
FRACTAL = '{"family": "fractal", "n": 2}'


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="handopt")


def one_line_error(r, *needles):
    """Exit 2 with exactly one line, ``handopt: error: ...``, holding every needle."""
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handopt: error: "), r.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def inspect_json(r) -> dict:
    assert r.exit_code == 0, (r.output, r.exception)
    return json.loads(r.stdout)


# --------------------------------------------------------------------------- (7) poses and rasters
def test_inspect_takes_a_huge_theta_as_the_same_orientation():
    """--pose 0 0 1e308 raised OverflowError inside the pose grid."""
    r = cli("inspect", "--design", RR, "--object", "T3", "--pose", 0, 0, "1e308", "--command", "closed")
    out = inspect_json(r)
    theta = out["pose"][2]
    assert -math.pi <= theta <= math.pi and theta == pytest.approx(math.remainder(1e308, 2 * math.pi))
    assert any("theta" in n and "same orientation" in n for n in out["notes"]), out["notes"]


@pytest.mark.parametrize("pose, needle", [
    ((0, "1e308", 0), "y in [-0.02, 0.22] m"),
    (("1 m", 0.06, 0), "x in [-0.12, 0.12] m"),
    ((0, "300 mm", 0), "y in [-0.02, 0.22] m"),
])
def test_inspect_refuses_a_pose_outside_the_pose_box(pose, needle):
    """A pose off the config's pose box was evaluated at the nearest grid pose, silently."""
    r = cli("inspect", "--design", RR, "--object", "T3", "--pose", *pose, "--command", "closed")
    one_line_error(r, "--pose", needle, "pose box")


def test_inspect_pose_box_is_the_configs(tmp_path):
    cfg = tmp_path / "box.yaml"
    cfg.write_text(TINY.read_text().replace("resolution:\n", "resolution:\n  pose_box: {x: [-0.05, 0.05], "
                                            "y: [0.0, 0.1]}\n  test_box: {x: [-0.02, 0.02], y: [0.03, 0.07]}\n"))
    r = cli("inspect", "--design", RR, "--object", "T3", "--pose", "0.08", "0.05", 0, "--command", "closed",
            "--config", cfg)
    one_line_error(r, "--pose", "x in [-0.05, 0.05] m")


def test_plot_poses_are_checked_like_inspects(tmp_path):
    pytest.importorskip("matplotlib")
    r = cli("plot", "design", "--design", RR, "--object", "T3", "--pose", 0, 5, 0, "-o", tmp_path / "x.svg")
    one_line_error(r, "--pose", "y in [-0.02, 0.22] m")
    assert not (tmp_path / "x.svg").exists()
    r = cli("plot", "design", "--design", RR, "--object", "T3", "--pose", 0, 0.08, "1e308", "-o", tmp_path / "y.svg")
    assert r.exit_code == 0, (r.output, r.exception)
    assert "same orientation" in r.stderr and (tmp_path / "y.svg").exists()


@pytest.mark.parametrize("extra, needle", [
    (["--dpi", "100000"], "'--dpi'"),                       # MemoryError before
    (["--dpi", "5000"], "20,000 px"),                       # 40,000 x 30,000 px at the default 8 x 6 in
    (["--size", "50", "40", "--dpi", "500"], "--dpi 10 to 400"),
])
def test_plot_raster_is_bounded_in_pixels(extra, needle, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "x.svg"  # SVG: the unbounded code writes it cheaply instead of allocating the raster
    r = cli("plot", "design", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0, *extra, "-o", out)
    one_line_error(r, needle)
    assert not out.exists()


@pytest.mark.parametrize("args, needle", [
    (["sweep", TINY, "--seed", str(2**63)], "--seed"),
    (["sweep", TINY, "--limit", "100000000"], "--limit"),
    (["sweep", TINY, "-j", "100000"], "--jobs"),
    (["sweep", TINY, "-j", "0"], "--jobs"),
    (["rank", TINY, "--top", "100000000"], "--top"),
    (["plot", "ranking", TINY, "--top", "100000000", "-o", "x.png"], "--top"),
])
def test_numeric_options_are_bounded(args, needle, monkeypatch, tmp_path):
    import handopt.sweep.runner

    monkeypatch.setattr(handopt.sweep.runner, "run_sweep", _fake_sweep([]))
    monkeypatch.chdir(tmp_path)
    one_line_error(cli(*args), needle)


def test_command_values_must_be_finite():
    cmd = '{"left": [NaN, 0], "right": [0, 0]}'
    r = cli("inspect", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0, "--command", cmd)
    one_line_error(r, "--command", "finite")


# --------------------------------------------------------------------------- (8) rank --metric
@pytest.mark.parametrize("metric", ["topology", "design_id", "palm", "n_objects"])
def test_rank_metric_must_be_a_metric_column(tiny_serial, metric):
    """--metric topology was accepted, and its CSV had the topology column twice."""
    r = cli("rank", tiny_serial, "--metric", metric, "--format", "csv")
    line = one_line_error(r, "--metric", repr(metric))
    for allowed in ("H", "H_norm", "cageable_fraction", "stable_fraction"):
        assert allowed in line


def test_rank_metric_columns_still_sort(tiny_serial):
    r = cli("rank", tiny_serial, "--metric", "cageable_fraction", "--format", "csv")
    assert r.exit_code == 0, r.output
    header = r.stdout.splitlines()[0].split(",")
    assert len(header) == len(set(header)) and header[3] == "cageable_fraction"


def test_rank_pareto_of_a_text_column_is_one_line(tiny_serial):
    """--pareto topology,H raised ValueError (a string is not a float)."""
    one_line_error(cli("rank", tiny_serial, "--pareto", "topology,H"), "--pareto", "topology")


# --------------------------------------------------------------------------- (11) sweep -j
def _fake_sweep(calls):
    def run_sweep(cfg, out, jobs=1, **kw):
        calls.append(jobs)
        return types.SimpleNamespace(done=0, skipped=0, errors=0, seconds=0.0, interrupted=None, dead_designs=[])
    return run_sweep


@pytest.mark.parametrize("given, expected", [([], 3), (["-j", "-1"], 3), (["-j", "1"], 1), (["-j", "2"], 2)])
def test_sweep_jobs_default_to_the_usable_cores(given, expected, monkeypatch, tmp_path):
    """-j defaulted to 1; -1 meant os.cpu_count(), not the cores this process may use."""
    import os

    import handopt.sweep.runner

    calls = []
    monkeypatch.setattr(handopt.sweep.runner, "run_sweep", _fake_sweep(calls))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    r = cli("sweep", TINY, "-o", tmp_path / "o.parquet", *given)
    assert r.exit_code == 0, (r.output, r.exception)
    assert calls == [expected]


def test_sweep_jobs_without_affinity_use_cpu_count(monkeypatch):
    import os

    from handopt.cli.common import usable_cores

    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert usable_cores() == 6


def test_sweep_help_says_the_default_is_the_usable_cores():
    r = cli("sweep", "--help")
    assert r.exit_code == 0
    text = " ".join(r.stdout.split())
    assert "usable cores" in text and "[default: 1]" not in text


# --------------------------------------------------------------------------- (12) smaller
@pytest.mark.parametrize("design, key", [
    ({"topology": "RR", "palm": 1e6, "d": [0.05, 0.045], "phi": [-0.2, 0.4]}, "palm"),
    ({"topology": "RR", "palm": 0.06, "d": [0.05, "2 m"], "phi": [-0.2, 0.4]}, "d_2"),
    ({"topology": "RR", "palm": 0.06, "d": [0.05, 0.045], "phi": [-0.2, 10]}, "phi_2"),
])
def test_inspect_design_has_the_config_readers_bounds(design, key):
    """palm: 1e6 (a kilometre-wide palm) was evaluated; configs cap lengths at 1 m."""
    r = cli("inspect", "--design", json.dumps(design), "--object", "T3", "--pose", 0, 0.08, 0, "--command", "closed")
    one_line_error(r, f"--design: {key}: expected")


def test_inspect_notes_a_clamped_command():
    cmd = '{"left": [5, 0], "right": [0, -9]}'
    out = inspect_json(cli("inspect", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0, "--command", cmd))
    assert out["command_used"]["left"][0] == pytest.approx(math.pi / 2)
    notes = out["notes"]
    assert len(notes) == 2 and all("clamped" in n for n in notes), notes
    assert "left[0] = 5 rad" in notes[0] and "right[1] = -9 rad" in notes[1]
    plain = inspect_json(cli("inspect", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0, "--command", "open"))
    assert plain["notes"] == []


def test_plot_notes_a_clamped_command_on_stderr(tmp_path):
    pytest.importorskip("matplotlib")
    r = cli("plot", "design", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0,
            "--command", '{"left": [5, 0], "right": [0, 0]}', "-o", tmp_path / "x.svg")
    assert r.exit_code == 0, (r.output, r.exception)
    assert "handopt: note: --command: left[0] = 5 rad" in r.stderr and "clamped" in r.stderr


def test_inspect_notes_a_command_a_fractal_design_ignores():
    out = inspect_json(cli("inspect", "--design", FRACTAL, "--object", "T3", "--pose", 0, 0, 0, "--command", "closed"))
    assert any("--command is ignored for fractal designs" in n for n in out["notes"]), out["notes"]
    assert inspect_json(cli("inspect", "--design", FRACTAL, "--object", "T3", "--pose", 0, 0, 0))["notes"] == []


@pytest.mark.parametrize("text", ["[1,2,3]", "3.5e-1x", '"abc"', "null"])
def test_design_that_is_neither_an_object_nor_an_id(text):
    """'[1,2,3]' was taken for a design id ("needs the --config it came from")."""
    for extra in ([], ["--config", TINY]):
        r = cli("inspect", "--design", text, "--object", "T3", "--pose", 0, 0.08, 0, *extra)
        one_line_error(r, "--design", "JSON object")


def test_a_hex_design_id_is_still_an_id():
    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs

    d = sample_designs(load_config(TINY))[0]
    out = inspect_json(cli("inspect", "--design", d.design_id[:10].upper(), "--object", "T3", "--pose", 0, 0.08, 0,
                           "--command", "closed", "--config", TINY))
    assert out["design_id"] == d.design_id


@pytest.mark.parametrize("key", ["nope.yaml", "nope.yml", "shapes/nope.json", "dir/thing"])
def test_a_missing_object_file_says_no_such_file(key):
    r = cli("inspect", "--design", RR, "--object", key, "--pose", 0, 0.08, 0)
    line = one_line_error(r, f"--object {key}: no such file")
    assert "unknown built-in object" not in line
    one_line_error(cli("inspect", "--design", RR, "--object", "nope", "--pose", 0, 0.08, 0),
                   "unknown built-in object 'nope'")


def test_rank_options_have_help():
    from handopt.cli.main import rank

    helps = {p.name: p.help for p in rank.params}
    assert helps["top"] and helps["family"]
    text = " ".join(cli("rank", "--help").stdout.split())
    assert "--top INTEGER RANGE Show the best" in text


@pytest.mark.parametrize("kind", ["energy", "wrench"])
def test_energy_and_wrench_help_offer_no_fractal_design(kind):
    from handopt.cli.plot import plot

    cmd = plot.commands[kind]
    design = next(p for p in cmd.params if p.name == "design_text")
    assert "fractal" not in design.help and "serial" in design.help.lower()


@pytest.mark.parametrize("fmt", ["table", "csv", "json"])
def test_objects_lists_the_builtin_objects(fmt):
    r = cli("objects", "--format", fmt)
    assert r.exit_code == 0, (r.output, r.exception)
    if fmt == "json":
        rows = {o["id"]: o for o in json.loads(r.stdout)}
        assert list(rows) == [f"T{i}" for i in range(1, 11)]
        assert rows["T1"] == {"id": "T1", "name": "disk-25", "kind": "circle", "L_m": 0.025, "symmetry_order": 0}
        assert rows["T3"]["kind"] == "polygon" and rows["T3"]["symmetry_order"] == 4
        assert rows["T3"]["L_m"] == pytest.approx(0.025 * math.sqrt(2))
        assert rows["T8"]["kind"] == "capsule" and rows["T7"]["kind"] == "ellipse"
    elif fmt == "csv":
        lines = r.stdout.splitlines()
        assert lines[0] == "id,name,kind,L_m,symmetry_order" and len(lines) == 11
        assert lines[1] == "T1,disk-25,circle,0.025,0"
    else:
        assert "square-50" in r.stdout and "tee-60" in r.stdout


@pytest.mark.parametrize("args, where", [
    (["inspect", "--design", RR, "--object", "T3", "--pose", "0", "0"], "handopt inspect"),
    (["inspect", "--design", RR, "--object", "T3", "--pose", 0, 0.08, 0, "--bogus"], "handopt inspect"),
    (["sweep"], "handopt sweep"),
    (["nope"], "handopt"),
    (["--bogus"], "handopt"),
    (["rank", "x", "--top", "0"], "handopt rank"),
    (["rank", "x", "--format", "xml"], "handopt rank"),
    (["plot", "design", "--pose", "1"], "handopt plot design"),
    (["plot", "ranking", "x", "--dpi", "abc", "-o", "x.png"], "handopt plot ranking"),
    (["plot", "nope"], "handopt plot"),
])
def test_click_usage_errors_are_one_line_in_handopts_style(args, where):
    r = cli(*args)
    line = one_line_error(r)
    assert line.endswith(f"(see {where} --help)"), line
    assert "Usage:" not in r.output and "Try '" not in r.output


def test_bare_commands_still_print_their_help():
    for args in ([], ["plot"]):
        r = cli(*args)
        assert "Usage:" in r.output and "handopt: error" not in r.output
