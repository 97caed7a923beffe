"""``handopt plot``: every kind renders a real picture, and the numbers behind them are
the ones ``handopt inspect`` and ``handopt rank`` print."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from click.testing import CliRunner  # noqa: E402
from matplotlib.image import imread  # noqa: E402

from handopt.cli.main import main  # noqa: E402

# Figures use the object-oriented API only; pyplot (global state, backend selection) must
# never be imported by them. Checked whenever nothing else imported it first.
PYPLOT_PRELOADED = "matplotlib.pyplot" in sys.modules

ROOT = Path(__file__).resolve().parents[1]
SMOKE = str(ROOT / "configs" / "smoke.yaml")
PX = (600, 800)  # default figure: 8 × 6 in at 100 dpi
# The smoke config's three-joint RRR design, with a command that cages the square at θ = 0.


def _smoke_rrr_id() -> str:
    """The smoke config's three-joint RRR design (its id depends on the resolution)."""
    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs

    return next(d.design_id for d in sample_designs(load_config(SMOKE)) if d.topology == "RRR")


RRR = _smoke_rrr_id()
CAGING = json.dumps({"left": [-0.3142, -1.5708, -0.3142], "right": [-0.3142, -1.5708, -0.3142]})
FRACTAL_CFG = """name: frac-plot-test
seed: 1
objects: [T1, T3]
resolution:
  fractal_angle_step: 90 deg
families:
  fractal:
    n: {values: [1, 2, 3]}
"""


def _sweep(cfg, out):
    r = subprocess.run([sys.executable, "-m", "handopt", "sweep", str(cfg), "-o", str(out), "-j", "1",
                        "--no-progress"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return str(out)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Smoke-sweep results (serial, ~10 s) and a tiny fractal sweep (depths 1–3)."""
    d = tmp_path_factory.mktemp("plot-results")
    (d / "frac.yaml").write_text(FRACTAL_CFG)
    return {"serial": _sweep(SMOKE, d / "smoke.parquet"), "fractal": _sweep(d / "frac.yaml", d / "frac.parquet")}


def run(*args):
    return CliRunner().invoke(main, ["plot", *map(str, args)], catch_exceptions=False)


def assert_picture(path, shape=PX):
    """The PNG exists, decodes, has the expected pixel size and is not blank."""
    assert os.path.getsize(path) > 1000
    img = imread(path)
    assert img.shape[:2] == shape
    rgb = img[..., :3].astype(float)
    assert rgb.std() > 0.05, "image is (nearly) uniform"
    assert (rgb.std(axis=(0, 1)) > 0.02).any()


def assert_svg(path):
    text = Path(path).read_text()
    assert "<svg" in text[:2000] and "</svg>" in text[-200:]


def kinds(results, tmp):
    serial = ["--design", RRR, "--object", "T3", "--config", SMOKE]
    return {
        "design": ["design", *serial, "--pose", 0, 0.06, 0, "--command", CAGING],
        "fractal-design": ["design", "--design", '{"family": "fractal", "n": 3}', "--object", "T3",
                           "--pose", 0, 0, "10 deg"],
        "energy": ["energy", *serial, "--command", CAGING],
        "wrench": ["wrench", "--design", RRR, "--object", "T9", "--config", SMOKE, "--pose", 0, 0.06, 0],
        "wrench-2d": ["wrench", "--design", RRR, "--object", "T1", "--config", SMOKE, "--pose", 0, 0.06, 0],
        "ranking": ["ranking", results["serial"]],
        "fractal-ranking": ["ranking", results["fractal"]],
        "pareto": ["pareto", results["serial"], "--x", "H", "--y", "cageable_fraction"],
    }


@pytest.mark.parametrize("kind", ["design", "fractal-design", "energy", "wrench", "wrench-2d", "ranking",
                                  "fractal-ranking", "pareto"])
def test_every_kind_writes_png_and_svg(kind, results, tmp_path):
    args = kinds(results, tmp_path)[kind]
    png, svg = tmp_path / f"{kind}.png", tmp_path / f"{kind}.svg"
    r = run(*args, "-o", png)
    assert r.exit_code == 0, r.output
    assert_picture(png)
    r = run(*args, "-o", svg)
    assert r.exit_code == 0, r.output
    assert_svg(svg)
    assert PYPLOT_PRELOADED or "matplotlib.pyplot" not in sys.modules


def test_size_and_dpi_options(results, tmp_path):
    out = tmp_path / "small.png"
    assert run("ranking", results["serial"], "--size", 4, 3, "--dpi", 50, "-o", out).exit_code == 0
    assert_picture(out, shape=(150, 200))


def test_energy_map_is_non_uniform_with_arrows_and_matches_inspect():
    from handopt import plot as P
    from handopt.config import load_config
    from handopt.inspection import inspect_design, load_shape, parse_design
    from handopt.sweep.tasks import settings_from_config

    cfg = load_config(SMOKE)
    case = P.serial_case(parse_design(RRR, cfg), load_shape("T3"), settings_from_config(cfg)["serial"])
    assert case.sd.n_joints == 3
    _, _, nodes = P.parse_command(CAGING, case.fm)
    d = P.energy_data(case, nodes, 0.0)
    E = d["E"][d["feasible"]]
    assert np.isfinite(E).all() and E.std() > 1e-3 and E.max() - E.min() > 0.05  # tens of mJ apart
    assert (~np.isnan(d["W"][..., 0]) & d["feasible"]).sum() > 20
    assert d["caged"].any() and not d["caged"].all()
    g = d["grid"]
    for x, y in [(0.0, 0.04), (0.06, 0.06), (-0.04, 0.1)]:
        i, j = int(np.argmin(abs(g.xs - x))), int(np.argmin(abs(g.ys - y)))
        ins = inspect_design(RRR, "T3", (x, y, 0.0), CAGING, cfg)
        assert ins["feasible"] == bool(d["feasible"][i, j])
        assert ins["caged"] == bool(d["caged"][i, j])
        assert ins["energy"] == pytest.approx(d["E"][i, j], abs=1e-12)
        if ins["wrench"] is None:
            assert np.isnan(d["W"][i, j]).any()
        else:
            assert np.allclose(ins["wrench"], d["W"][i, j], atol=1e-9)


def test_wrench_radius_is_printed_and_matches_inspect(tmp_path):
    from handopt.config import load_config
    from handopt.inspection import inspect_design

    r = run("wrench", "--design", RRR, "--object", "T9", "--config", SMOKE, "--pose", 0, 0.06, 0,
            "-o", tmp_path / "w.png")
    assert r.exit_code == 0
    printed = float(r.stdout.split("radius:")[1].split()[0])
    ins = inspect_design(RRR, "T9", ("0", "0.06", "0"), CAGING, load_config(SMOKE))
    assert ins["radius"] > 0
    assert printed == pytest.approx(ins["radius"], rel=1e-5)


def test_pareto_prints_the_rank_front(results, tmp_path):
    from handopt.rank import aggregate_designs, pareto_front
    from handopt.sweep.results import read_results

    r = run("pareto", results["serial"], "--x", "H", "--y", "cageable_fraction", "-o", tmp_path / "p.png")
    assert r.exit_code == 0
    d = aggregate_designs(read_results(results["serial"]))
    front = set(d.loc[pareto_front(d, ["H", "cageable_fraction"]), "design_id"])
    assert front and all(any(line.startswith(i) for line in r.stdout.splitlines()) for i in front)


@pytest.mark.parametrize("args, needle", [
    (["energy", "--design", '{"family": "fractal", "n": 2}', "--object", "T3", "--command", "closed"],
     "needs a design with energy maps (serial); fractal hands have none"),
    (["design", "--design", '{"topology": "RRX"}', "--object", "T3", "--pose", 0, 0.05, 0],
     "--design: unknown topology 'RRX'; expected one of R, P,"),
    (["design", "--design", RRR, "--config", SMOKE, "--object", "T3", "--pose", 0, "5 furlongs", 0], "--pose"),
    (["energy", "--design", RRR, "--config", SMOKE, "--object", "T3", "--command", "[1]"], "--command"),
])
def test_bad_input_exits_2_with_one_line(args, needle, tmp_path):
    r = run(*args, "-o", tmp_path / "x.png")
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handopt: error:") and needle in lines[0]


def test_bad_output_and_metric_exit_2(results, tmp_path):
    assert run("ranking", results["serial"], "-o", tmp_path / "x.pdf").exit_code == 2
    assert run("ranking", results["serial"], "-o", tmp_path / "nodir" / "x.png").exit_code == 2
    r = run("pareto", results["serial"], "--x", "H", "--y", "nonsense", "-o", tmp_path / "x.png")
    assert r.exit_code == 2 and "nonsense" in r.stderr


def test_metrics_are_numeric_columns_and_a_fractal_one_plots_its_family_only(results, tmp_path):
    """``--metric topology`` crashed inside matplotlib; a fractal metric on mixed results
    drew an empty serial panel; ``--size 800 600`` (inches) asked for 80,000 px."""
    import shutil

    from handopt.plot import ranking_figure
    from handopt.rank import aggregate_designs
    from handopt.sweep.results import read_results

    for args in (["ranking", results["serial"], "--metric", "topology"],
                 ["pareto", results["serial"], "--x", "design_id", "--y", "H"]):
        r = CliRunner().invoke(main, ["plot", *map(str, args), "-o", str(tmp_path / "x.png")])
        assert r.exit_code == 2 and "unknown metric" in r.output and "Traceback" not in r.output, r.output
    r = CliRunner().invoke(main, ["plot", "ranking", str(results["serial"]), "--size", "800", "600",
                                  "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "--size" in r.output and not (tmp_path / "x.png").exists()
    mixed = tmp_path / "mixed.parquet"
    mixed.mkdir()
    for fam in ("serial", "fractal"):
        for part in Path(results[fam]).glob("part-*.parquet"):
            shutil.copy(part, mixed / f"part-{fam}-{part.name[5:]}")
    designs = aggregate_designs(read_results(mixed))
    assert set(designs["family"]) == {"serial", "fractal"}
    assert len(ranking_figure(designs, "stable_fraction").axes) == 1
    assert len(ranking_figure(designs, "H").axes) == 1  # a serial metric: the serial panel only
    assert len(ranking_figure(designs).axes) == 1 + 3  # no metric: each family's default panel
    assert run("ranking", mixed, "--metric", "stable_fraction", "-o", tmp_path / "m.png").exit_code == 0


def _python(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)


@pytest.mark.parametrize("kind, args", [("design", ["--pose", "0", "0.06", "0"]),
                                        ("trajectories", ["--command", "closed"])])
def test_missing_matplotlib_exits_2_with_one_line(tmp_path, kind, args):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from handopt.cli.main import main\n"
            f"sys.argv = ['handopt', 'plot', {kind!r}, '--design', {RRR!r}, '--config', {SMOKE!r},"
            f" '--object', 'T3', *{args!r}, '-o', {str(tmp_path / 'x.png')!r}]\n"
            "main()")
    r = _python(code)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == ["handopt: error: plotting needs matplotlib: pip install 'handopt[plot]'"]
    assert r.stdout == "" and not (tmp_path / "x.png").exists()


def test_cli_import_is_light_and_help_works_without_matplotlib():
    r = _python("import sys; import handopt.cli.main, handopt.cli.plot\n"
                "heavy = [m for m in ('matplotlib', 'numpy', 'pandas', 'scipy') if m in sys.modules]\n"
                "assert not heavy, heavy")
    assert r.returncode == 0, r.stderr
    r = _python("import sys; sys.modules['matplotlib'] = None\nfrom handopt.cli.main import main\n"
                "sys.argv = ['handopt', 'plot', 'energy', '--help']\nmain()")
    assert r.returncode == 0 and "--command" in r.stdout
