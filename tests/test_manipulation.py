"""Quasi-static motion, the manipulation graph and plans (docs/model.md §11).

The fast kernels against the plain-loop reference (handopt.testing.reference_manipulation)
on random small maps; rest poses against ``inspect`` energies; plans replayed through
``simulate``; the constructed cases and bad input of the CLI.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from handopt.families.serial.design import SerialDesign
from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.manipulation import manipulation_graph, manipulation_scores, state_index
from handopt.families.serial.maps import design_maps
from handopt.families.serial.motion import quasi_static_walk
from handopt.inspection import default_config, inspect_design
from handopt.manipulation import plan_design, simulate_design
from handopt.objects import builtin
from handopt.testing.reference_manipulation import (
    reference_barrier,
    reference_graph,
    reference_scores,
    reference_walk,
)

EPS_MOVE = 1e-6
#: Straight two-link fingers on a 60 mm palm: the hand-made design that turns the square
#: (the fingertips pinch two opposite sides off-centre, and switching which finger is more
#: closed rolls the square a step at a time; docs/model.md §11).
TURNER = {"topology": "RR", "palm": 0.06, "d": [0.05, 0.04], "phi": [0, 0]}


def _random_maps(rng, C, shape):
    """Energy maps with wells (caged states), zero plateaus and exact ties."""
    nx, ny, nt = shape
    X, Y, T = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nt), indexing="ij")
    E = np.empty((C,) + shape)
    for c in range(C):
        x0, y0, t0 = rng.uniform(1, nx - 2), rng.uniform(1, ny - 2), rng.uniform(0, nt)
        bowl = 0.02 * ((X - x0) ** 2 + (Y - y0) ** 2) + 0.01 * (1 - np.cos(2 * np.pi * (T - t0) / nt))
        bumps = 0.03 * rng.random(shape) * (rng.random(shape) < 0.3)
        E[c] = np.round(np.maximum(bowl - 0.02, 0) + bumps, 3)  # rounding makes ties
    feas = rng.random(shape) > 0.1
    return np.where(feas, E, np.inf), feas


def _grid(shape, period):
    nx, ny, nt = shape
    thetas = np.arange(nt) * (period / nt if period else 0.0)
    return PoseGrid(np.arange(nx) * 0.01, np.arange(ny) * 0.01, thetas, period, np.ones((nx, ny), bool))


@pytest.mark.parametrize("nt,period", [(1, 0.0), (2, math.pi), (3, 2 * math.pi / 3), (6, 2 * math.pi)])
def test_graph_equals_the_reference_on_random_maps(nt, period):
    rng = np.random.default_rng(10 + nt)
    for trial in range(3):
        shape = (7, 6, nt)
        E, feas = _random_maps(rng, 5, shape)
        grid = _grid(shape, period)
        power = lambda q: np.unravel_index(q, shape)[1] == 1  # noqa: E731
        g = manipulation_graph(E, feas, grid, lambda p: np.array([power(q) for q in p], bool), 0.004, EPS_MOVE)
        ref = reference_graph(E, 0.004, EPS_MOVE, power)
        assert list(zip(g.command.tolist(), g.pose.tolist())) == ref["states"]
        assert ref["states"], "the random maps should have caged rest states"
        for s, (c, q) in enumerate(ref["states"]):
            dst, wind = g.successors(s)
            fast = {(int(g.command[v]), int(g.pose[v]), int(w)) for v, w in zip(dst, wind) if v != s}
            assert fast == {(c2, q2, w) for (c2, q2), w in ref["edges"][(c, q)]}
        fast_sets = {frozenset(np.flatnonzero(g.component == k)) for k in np.unique(g.component)}
        ref_sets = {}
        for s, st in enumerate(ref["states"]):
            ref_sets.setdefault(ref["component"][st], set()).add(s)
        assert fast_sets == {frozenset(v) for v in ref_sets.values()}
        assert manipulation_scores(g) == reference_scores(ref, period, grid.steps[2])


def test_walks_and_barriers_equal_the_reference():
    from handopt.families.serial.caging import escape_barrier

    rng = np.random.default_rng(4)
    shape = (8, 7, 4)
    E, feas = _random_maps(rng, 4, shape)
    B = escape_barrier(E, feas)
    for c in range(4):
        assert np.array_equal(B[c], reference_barrier(E[c]))
        for q in rng.choice(np.flatnonzero(feas.ravel()), 25, replace=False):
            w = quasi_static_walk(E[c], int(q), EPS_MOVE)
            path, wind, escaped = reference_walk(E[c], np.unravel_index(q, shape), EPS_MOVE)
            assert w.poses.tolist() == [int(np.ravel_multi_index(p, shape)) for p in path]
            assert (w.escaped, w.winding) == (escaped, wind)
            assert np.all(np.diff(w.energies) < -EPS_MOVE)


def test_circles_never_turn_and_single_joint_hands_never_switch_grasp_kind():
    cfg = default_config()
    res, const = cfg.resolution, cfg.constants
    designs = [SerialDesign("R", 0.12, (0.059,), (-0.31,)), SerialDesign("P", 0.12, (0.048,), (-0.32,)),
               SerialDesign("R", 0.08, (0.041,), (-0.11,))]
    seen_states = 0
    for d in designs:
        for obj in ("T1", "T3", "T9", "T10"):
            m = design_maps(d, builtin(obj), res, const, 0, "single", const.eps_move)
            s = manipulation_scores(m.graph())
            seen_states += s["rest_states"]
            assert s["power_pinch"] == 0.0 and s["continuous_rotation"] == 0.0
            if obj == "T1":
                assert s["reorientation_range"] == 0.0
    assert seen_states > 100  # the cases are not empty
    disk = design_maps(SerialDesign(**{k: tuple(v) if isinstance(v, list) else v for k, v in TURNER.items()}),
                       builtin("T1"), res, const, 0, "disk", const.eps_move)
    s = manipulation_scores(disk.graph())
    assert s["rest_states"] > 0 and s["reorientation_range"] == 0.0 and s["continuous_rotation"] == 0.0


def test_a_single_joint_hand_that_seats_the_triangle_has_one_state_pose():
    """The constructed single-joint case: straight telescoping fingers leaning 17° inward
    on an 80 mm palm make, with the palm, a wedge the triangle fits at exactly one grid
    pose. A P link only slides along its own axis, so no command moves the triangle: every
    sampled command's only state is that pose, resting on the palm (power). One pose, one
    grasp kind: no reorientation and no power-pinch switch (docs/model.md §11)."""
    cfg = default_config()
    res, const = cfg.resolution, cfg.constants
    m = design_maps(SerialDesign("P", 0.08, (0.06,), (-0.3,)), builtin("T5"), res, const, 0, "wedge", EPS_MOVE)
    g = m.graph()
    assert len(g.rests) == 1 and len(g.pose) == res.commands + 2  # every command (and open, closed), one pose
    assert g.power.all()
    ix, iy, it = np.unravel_index(g.rests[0], (len(g.grid.xs), len(g.grid.ys), len(g.grid.thetas)))
    assert math.isclose(g.grid.xs[ix], 0.0, abs_tol=1e-12) and math.isclose(g.grid.ys[iy], 0.03) and it == 0
    s = manipulation_scores(g)
    assert s["reorientation_range"] == 0.0 and s["power_pinch"] == 0.0 and s["continuous_rotation"] == 0.0


def test_the_turner_turns_the_square_and_its_plan_replays_through_simulate():
    text = json.dumps(TURNER)
    cfg = default_config()
    sd = SerialDesign(**{k: tuple(v) if isinstance(v, list) else v for k, v in TURNER.items()})
    m = design_maps(sd, builtin("T3"), cfg.resolution, cfg.constants, 0, "x", EPS_MOVE)
    assert manipulation_scores(m.graph())["reorientation_range"] >= math.pi / 2
    plan = plan_design(text, "T3", ("0", "0.04", "0"), rotate=math.pi / 2)
    assert plan["steps"] and plan["switches"] == len(plan["steps"]) - 1
    assert math.isclose(plan["steps"][-1]["rest_pose"]["theta_unwrapped"] - plan["start"]["theta"], math.pi / 2)
    cur = plan["start"]
    for step in plan["steps"]:
        sim = simulate_design(text, "T3", json.dumps(step["command"]), (cur["x"], cur["y"], cur["theta"]))
        assert sim["outcome"] == "rest" and sim["caged"]
        for k in ("x", "y", "theta"):
            assert sim["rest_pose"][k] == step["rest_pose"][k]
        assert sim["grasp"] == step["grasp"]
        cur = sim["rest_pose"]


def test_rest_poses_are_local_minima_of_inspect_energies():
    """Each rest pose's energy, and its 26 neighbours', read through ``handopt inspect``."""
    cfg = default_config()
    text = json.dumps(TURNER)
    h, ht = cfg.resolution.pose_step, cfg.resolution.angle_step
    checked = 0
    for command, start in (("closed", ("0.0", "0.05", "0")), ('{"left": [0.1428, -0.4284], "right": [-0.7140, '
                                                                '-0.9996]}', ("-0.01", "0.07", "0.2618"))):
        sim = simulate_design(text, "T3", command, start)
        assert sim["outcome"] == "rest"
        r = sim["rest_pose"]
        e0 = inspect_design(text, "T3", (r["x"], r["y"], r["theta"]), command)["energy"]
        assert math.isclose(e0, r["energy"], rel_tol=0, abs_tol=1e-12)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for dt in (-1, 0, 1):
                    if di == dj == dt == 0:
                        continue
                    out = inspect_design(text, "T3", (r["x"] + di * h, r["y"] + dj * h, r["theta"] + dt * ht),
                                         command)
                    if out["feasible"]:
                        assert out["energy"] >= e0 - EPS_MOVE
                        checked += 1
    assert checked > 30


def test_state_index_finds_states_and_refuses_escapes():
    cfg = default_config()
    sd = SerialDesign("RR", 0.06, (0.05, 0.04), (0.0, 0.0))
    g = design_maps(sd, builtin("T3"), cfg.resolution, cfg.constants, 0, "x", EPS_MOVE).graph()
    idx = state_index(g, g.command, g.pose)
    assert np.array_equal(idx, np.arange(g.n_states))
    assert np.all(state_index(g, g.command[:5], np.full(5, -1)) == -1)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "handopt", *args], capture_output=True, text=True, timeout=300)


def test_cli_plan_and_simulate_outputs_and_bad_input():
    d = json.dumps(TURNER)
    ok = _cli("plan", "--design", d, "--object", "T3", "--from", "0", "0.04", "0", "--rotate", "90",
              "--format", "table")
    assert ok.returncode == 0 and "switches" in ok.stdout
    cases = [
        (("simulate", "--design", d, "--object", "T3", "--command", "open", "--from", "0", "0.3", "0"), 2, "pose box"),
        (("simulate", "--design", d, "--object", "T3", "--command", "open", "--from", "0", "0", "0"), 2,
         "infeasible"),
        (("simulate", "--design", d, "--object", "T3", "--command", '{"left": [1]}', "--from", "0", "0.05", "0"),
         2, "--command"),
        (("simulate", "--design", d, "--object", "T3", "--command", '{"left": [1], "right": [1]}', "--from", "0",
          "0.05", "0"), 2, "2 set points"),
        (("plan", "--design", d, "--object", "T1", "--from", "0", "0.05", "0", "--rotate", "90"), 2, "circle"),
        (("plan", "--design", d, "--object", "T3", "--from", "0", "0.2", "0", "--rotate", "90"), 1, "not caged"),
        (("plan", "--design", d, "--object", "T3", "--from", "0", "0.05", "0", "--rotate", "ninety"), 2,
         "--rotate"),
        (("plan", "--design", d, "--object", "T3", "--from", "0", "0.05", "0"), 2, "exactly one"),
        (("plan", "--design", '{"family": "fractal", "n": 2}', "--object", "T3", "--from", "0", "0.05", "0",
          "--rotate", "90"), 2, "serial"),
    ]
    for args, code, words in cases:
        r = _cli(*args)
        assert r.returncode == code, (args, r.stderr)
        assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)


@pytest.mark.parametrize("eps_cage", [0.004, 0.0])
def test_one_flood_gives_the_caged_flags_and_the_states(eps_cage):
    from handopt.families.serial.kernels.motion import caged_and_rest_states, rest_states
    from handopt.families.serial.kernels.scoring import caged_at

    rng = np.random.default_rng(8)
    shape = (7, 6, 3)
    E, feas = _random_maps(rng, 6, shape)
    flat, fe = np.ascontiguousarray(E.reshape(6, -1)), np.ascontiguousarray(feas.ravel())
    tidx = np.flatnonzero(rng.random(flat.shape[1]) < 0.5).astype(np.int64)
    caged, cmd, pose = caged_and_rest_states(flat, fe, *shape, tidx, eps_cage, EPS_MOVE)
    assert np.array_equal(caged, caged_at(flat, fe, *shape, tidx, eps_cage))
    c2, p2 = rest_states(flat, fe, *shape, eps_cage, EPS_MOVE)
    assert np.array_equal(cmd, c2) and np.array_equal(pose, p2) and len(cmd) > 0
