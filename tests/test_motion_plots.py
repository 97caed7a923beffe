"""Quasi-static motion figures (``handopt plot trajectories|endpoints|plan``) and the
endpoint experiment behind the Fig. 4A histogram (docs/model.md §11)."""
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from click.testing import CliRunner  # noqa: E402
from matplotlib.image import imread  # noqa: E402

from handopt.cli.main import main  # noqa: E402
from handopt.families.serial.endpoints import (  # noqa: E402
    ESCAPE,
    INFEASIBLE,
    REST,
    endpoint_experiment,
    start_grid,
)

ROOT = Path(__file__).resolve().parents[1]
SMOKE = str(ROOT / "configs" / "smoke.yaml")
PX = (600, 800)
CAGING = json.dumps({"left": [-0.3142, -1.5708, -0.3142], "right": [-0.3142, -1.5708, -0.3142]})
FRACTAL = json.dumps({"family": "fractal", "n": 2})


def _smoke_rrr():
    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs

    cfg = load_config(SMOKE)
    return cfg, next(d for d in sample_designs(cfg) if d.topology == "RRR")


CFG, RRR = _smoke_rrr()


def run(*args):
    return CliRunner().invoke(main, ["plot", *map(str, args)], catch_exceptions=False)


def assert_picture(path):
    img = imread(path)
    assert img.shape[:2] == PX
    assert img[..., :3].std() > 0.05


def one_line_error(r, code):
    assert r.exit_code == code, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handopt: error: "), r.stderr
    return lines[0]


# ------------------------------------------------------------------ the CLI
def test_trajectories_writes_png(tmp_path):
    out = tmp_path / "t.png"
    r = run("trajectories", "--design", RRR.design_id, "--object", "T3", "--command", CAGING, "--theta", "30 deg",
            "--config", SMOKE, "-o", out)
    assert r.exit_code == 0, r.output
    assert_picture(out)


def test_trajectories_notes_a_snapped_theta(tmp_path):
    r = run("trajectories", "--design", RRR.design_id, "--object", "T3", "--command", "closed", "--theta", "10 deg",
            "--config", SMOKE, "-o", tmp_path / "t.png")
    assert r.exit_code == 0, r.output
    assert "grid's orientation 0 rad" in r.stderr


def test_endpoints_writes_png_and_prints_the_shares(tmp_path):
    out = tmp_path / "e.png"
    r = run("endpoints", "--design", RRR.design_id, "--object", "T3", "--config", SMOKE, "-o", out)
    assert r.exit_code == 0, r.output
    assert_picture(out)
    assert "30 starts x 34 commands" in r.stdout and "below 10 %:" in r.stdout


@pytest.mark.parametrize("rotate", ["-30", "-0.5236 rad"])  # degrees, or a rounded angle in any unit
def test_plan_writes_png_and_prints_its_steps(rotate, tmp_path):
    out = tmp_path / "p.png"
    r = run("plan", "--design", RRR.design_id, "--object", "T3", "--from", "-0.08", "0.04", "30 deg",
            "--rotate", rotate, "--config", SMOKE, "-o", out)
    assert r.exit_code == 0, r.output
    assert_picture(out)
    lines = r.stdout.strip().splitlines()
    assert lines[0].startswith("plan: 1 step(s)") and "turned -30 deg" in lines[-1]


def test_no_plan_exits_1_with_the_reason(tmp_path):
    out = tmp_path / "p.png"
    r = run("plan", "--design", RRR.design_id, "--object", "T3", "--from", "0", "0.06", "0", "--rotate", "90",
            "--config", SMOKE, "-o", out)
    assert "no plan: a turn of 3 θ steps is not reachable" in one_line_error(r, 1)
    assert not out.exists()
    # an infeasible start (the square overlapping the palm) is bad input, as for `handopt plan`
    r = run("plan", "--design", RRR.design_id, "--object", "T3", "--from", "0", "0", "0", "--to", "0", "0.08", "0",
            "--config", SMOKE, "-o", out)
    assert "infeasible pose" in one_line_error(r, 2)


@pytest.mark.parametrize("extra, needle", [
    (["--rotate", "abc"], "--rotate"),
    (["--rotate", "7"], "at least one orientation step (30 deg"),
    (["--rotate", "0"], "at least one orientation step"),
    (["--rotate", "inf"], "finite"),
    ([], "exactly one goal"),
    (["--rotate", "30", "--to", "0", "0.08", "0"], "exactly one goal"),
    (["--to", "0", "5", "0"], "outside the config's pose box"),
])
def test_bad_plan_goal_exits_2(extra, needle, tmp_path):
    r = run("plan", "--design", RRR.design_id, "--object", "T3", "--from", "0", "0.06", "0", *extra,
            "--config", SMOKE, "-o", tmp_path / "p.png")
    assert needle in one_line_error(r, 2)


def test_rotating_a_circle_is_bad_input(tmp_path):
    r = run("plan", "--design", RRR.design_id, "--object", "T1", "--from", "0", "0.06", "0", "--rotate", "30",
            "--config", SMOKE, "-o", tmp_path / "p.png")
    assert "circle" in one_line_error(r, 2)


@pytest.mark.parametrize("kind, extra", [
    ("trajectories", ["--command", "closed"]),
    ("endpoints", []),
    ("plan", ["--from", "0", "0.06", "0", "--rotate", "30"]),
])
def test_fractal_design_exits_2(kind, extra, tmp_path):
    r = run(kind, "--design", FRACTAL, "--object", "T3", *extra, "-o", tmp_path / "x.png")
    assert "fractal hands have none" in one_line_error(r, 2)
    assert not (tmp_path / "x.png").exists()


def test_bad_command_and_output_exit_2(tmp_path):
    r = run("trajectories", "--design", RRR.design_id, "--object", "T3", "--command", "[1, 2]", "--config", SMOKE,
            "-o", tmp_path / "t.png")
    assert "--command" in one_line_error(r, 2)
    r = run("endpoints", "--design", RRR.design_id, "--object", "T3", "--config", SMOKE, "-o", tmp_path / "x.pdf")
    assert ".png or .svg" in one_line_error(r, 2)


# ------------------------------------------------------------------ the experiment
@pytest.fixture(scope="module")
def maps():
    from handopt.families.registry import get
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.maps import design_maps
    from handopt.objects import builtin

    st = get("serial").settings(CFG)
    return design_maps(design_from_params(RRR.topology, RRR.params), builtin("T3"), st.resolution, st.constants,
                       st.seed, RRR.design_id, st.constants.eps_move)


@pytest.mark.parametrize("res", ["smoke", "default"])
def test_start_grid_is_30_distinct_test_poses_at_the_first_orientation(res, maps):
    from handopt.config import Resolution
    from handopt.families.serial.grids import pose_grid

    g = maps.grid if res == "smoke" else pose_grid(Resolution(), 4)
    s = start_grid(g)
    assert s.shape == (30,) and len(set(s.tolist())) == 30
    i, j, t = np.unravel_index(s, g.shape)
    assert g.test[i, j].all() and (t == 0).all()
    # 6 columns in x, mirror-symmetric like the hand; 5 rows in y
    xs = np.unique(g.xs[i])
    assert len(xs) == 6 and np.allclose(xs, -xs[::-1]) and len(np.unique(j)) == 5


def _neighbour_energies(E, q, shape):
    nx, ny, nt = shape
    i, j, t = np.unravel_index(q, shape)
    out = []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dt in ((-1, 0, 1) if nt > 1 else (0,)):
                if (di, dj, dt) != (0, 0, 0):
                    out.append(E[i + di, j + dj, (t + dt) % nt])
    return np.array(out)


def test_rest_endpoints_are_local_minima_and_shares_are_percentages(maps):
    ep = endpoint_experiment(maps, start_grid(maps.grid))
    C = maps.n_sampled
    assert ep.outcome.shape == (30, C) and (ep.rows == np.arange(C)).all()
    rest = ep.outcome == REST
    assert rest.any()
    for r, k in zip(*np.nonzero(rest)):
        E = maps.field.E[k]
        q = ep.rest[r, k]
        nb = _neighbour_energies(E, q, maps.grid.shape)
        assert np.isfinite(E.ravel()[q])
        assert not (nb[np.isfinite(nb)] < E.ravel()[q] - maps.eps_move).any()
    s = ep.share[rest]
    assert np.all((s >= 0) & (s <= 100))
    assert np.isnan(ep.share[~rest]).all() and (ep.rest[~rest] == -1).all()
    # infeasible exactly where the start has no finite energy under that command
    bad = ~np.isfinite(maps.field.E.reshape(len(maps.field.E), -1)[:C][:, ep.starts].T)
    assert ((ep.outcome == INFEASIBLE) == bad).all() and bad.any()


def test_experiment_agrees_with_single_walks(maps):
    from handopt.families.serial.motion import endpoint_share

    starts = start_grid(maps.grid)
    ep = endpoint_experiment(maps, starts, rows=[0, 5, maps.open_row, maps.n_sampled - 1])
    for r, s in enumerate(starts):
        for k, row in enumerate(ep.rows):
            E = maps.field.E[row]
            if not np.isfinite(E.ravel()[s]):
                continue
            w = maps.walk(int(row), int(s))
            assert ep.outcome[r, k] == (ESCAPE if w.escaped else REST)
            if not w.escaped:
                assert ep.rest[r, k] == w.end and ep.winding[r, k] == w.winding
                assert ep.share[r, k] == pytest.approx(endpoint_share(E, w.end))
                assert ep.moved[r, k] == (w.end != s)


def test_an_escaped_walk_has_nan_share_and_an_infeasible_start_is_reported():
    # a ramp falling toward x = 0 with one infeasible pose: every walk slides to the border
    nx, ny, nt = 7, 5, 1
    grid = SimpleNamespace(shape=(nx, ny, nt))
    E = np.broadcast_to(np.arange(nx, dtype=float)[:, None, None], (nx, ny, nt)).copy()
    E[4, 2, 0] = np.inf
    E2 = E.copy()
    E2[3, 2, 0] = -1.0  # a pit: the second command holds the object there
    fake = SimpleNamespace(grid=grid, field=SimpleNamespace(E=np.stack([E, E2])), n_sampled=2, eps_move=1e-6)
    starts = np.array([(5 * ny + 2) * nt, (4 * ny + 2) * nt, (3 * ny + 2) * nt])
    ep = endpoint_experiment(fake, starts)
    assert ep.outcome.tolist() == [[ESCAPE, REST], [INFEASIBLE, INFEASIBLE], [ESCAPE, REST]]
    assert np.isnan(ep.share[0, 0]) and np.isnan(ep.share[1]).all()
    assert ep.rest[0, 1] == starts[2] and ep.share[0, 1] == 0.0
    assert ep.counts() == {"rest": 2, "escaped": 2, "infeasible start": 2} and ep.runs == 4
    assert ep.below(10.0) == (100.0, 50.0)
