"""A pose step that leaves test-box edges without grid poses is announced (docs/cli.md)."""
import pytest

from handopt.config import load_config_text
from handopt.config.models import Box, Resolution
from handopt.families.serial.grids import coverage_warnings, pose_grid
from handopt.sweep.optimize import optimize
from handopt.sweep.runner import run_sweep

TINY = """
name: tiny
seed: 3
objects: [T3]
resolution: {{joint_samples: 4, pose_step: {step}, commands: 8}}
families:
  serial: {{topologies: [RR], sampler: sobol, count: 3, palm: {{values: [60 mm]}}}}
"""


@pytest.mark.parametrize("step", [0.01, 0.02, 0.005, 0.01 / 1.5, 0.0025])
def test_steps_that_reach_every_edge_are_quiet(step):
    assert coverage_warnings(Resolution(pose_step=step)) == []


def test_a_step_that_misses_an_edge_names_the_region_covered():
    res = Resolution(pose_step=0.006667)
    (msg,) = coverage_warnings(res)
    grid = pose_grid(res, 0)
    last_x = grid.xs[grid.test.any(axis=1)][-1]
    assert last_x < 0.08 - 0.005  # the lattice stops short of the test box's right edge ...
    assert f"x [-0.079998, {last_x:.6g}] of [-0.08, 0.08]" in msg and "resolution.pose_step 6.667 mm" in msg
    # ... and one axis alone is named when only it misses
    (msg,) = coverage_warnings(Resolution(pose_step=0.01, test_box=Box(x=(-0.08, 0.08), y=(0.0, 0.155))))
    assert "y [0, 0.15] of [0, 0.155]" in msg and " x [" not in msg


def test_sweep_warns_once_and_optimize_not_for_its_own_levels(tmp_path):
    said = []
    run_sweep(load_config_text(TINY.format(step="15 mm"), "t.yaml"), tmp_path / "a.parquet", progress=False,
              log=said.append)
    assert sum("puts no grid pose" in m for m in said) == 1
    # 10 mm reaches every edge; optimize's level 1 (14.1 mm) does not, and says nothing of it
    said = []
    optimize(load_config_text(TINY.format(step="10 mm"), "t.yaml"), tmp_path / "o.parquet", top=1,
             progress=False, log=said.append)
    assert said and not any("puts no grid pose" in m for m in said)
    said = []
    optimize(load_config_text(TINY.format(step="15 mm"), "t.yaml"), tmp_path / "p.parquet", top=1,
             progress=False, log=said.append)
    assert sum("puts no grid pose" in m for m in said) == 1
