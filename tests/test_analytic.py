"""The analytic validation cases of docs/model.md §9 (with its tolerances: revision 2's exact
wrenches to 1e-6 relative)."""
import math

import numpy as np
import pytest

from handopt.config import Constants, Resolution
from handopt.families.serial.ball import ball_radius
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.evaluate import field_for
from handopt.families.serial.fields import finger_model, finger_tables
from handopt.families.serial.gradients import finger_gradients
from handopt.families.serial.grids import pose_grid
from handopt.objects import builtin

C = Constants()
RES = Resolution(joint_samples=12)
DISK = builtin("T1")  # radius 25 mm
R = 0.025


def left_energy(design, shape, poses, command_cfg, res=RES):
    """E_left at world poses (P, 3) for one command (joint values, snapped to the grid)."""
    fm = finger_model(design, C, res.joint_samples)
    idx = fm.grid.snap(command_cfg)
    node = int(np.ravel_multi_index(idx, fm.grid.shape))
    E, feas = finger_tables(fm, shape, np.asarray(poses, float), np.array([node]), C,
                            res.boundary_iterations, right=False)
    return E[:, 0], feas


def left_gradient(design, shape, pose, command_cfg, res=RES):
    """The exact ∂E_left/∂(x, y) at a world pose for one command (the kernel of
    :mod:`handopt.families.serial.gradients`), and E_left there."""
    fm = finger_model(design, C, res.joint_samples)
    node = int(np.ravel_multi_index(fm.grid.snap(command_cfg), fm.grid.shape))
    fg = finger_gradients(fm, shape, np.array([pose], float), C, res.boundary_iterations, False,
                          cmd_nodes=np.array([node]))
    assert fg.feasible[0]
    E, _ = left_energy(design, shape, [pose], command_cfg, res)
    return fg.grads[fg.node_grad[0, 0]][:2], E[0]


def tool_wrench(design, shape, pose, left, right, res):
    """The hand wrench the tool computes (:func:`field_for`: both fingers' exact gradients,
    their signs and the right finger's mirror) at ``pose``, a node of a pose grid anchored
    there, under the one command pair of grid nodes (``left``, ``right``)."""
    grid = pose_grid(res, shape.symmetry_order, anchor=pose)
    ev = field_for(design, shape, res, C, seed=0, design_id="analytic", grid=grid,
                   commands=np.array([[left, right]], dtype=np.int64))
    i = int(np.argmin(np.abs(grid.xs - pose[0])))
    j = int(np.argmin(np.abs(grid.ys - pose[1])))
    assert abs(grid.xs[i] - pose[0]) < 1e-12 and abs(grid.ys[j] - pose[1]) < 1e-12
    assert ev.field.feasible[i, j, 0]
    return ev.W[0, i, j, 0]


# --- case 1: a P finger pushing a disk with its tip ---------------------------------
P_DESIGN = SerialDesign("P", 0.08, (0.03,), (0.0,))
XB = -0.04  # base of the left finger


def s_contact(x, y):
    """Joint extension at which the tip cap first touches the disk (closed form)."""
    e = x - XB
    return y - math.sqrt((R + C.r_link) ** 2 - e * e) - P_DESIGN.d[0]


def test_p_finger_on_axis_wrench_is_F_along_axis():
    pose = (XB, 0.09, 0.0)
    g, E = left_gradient(P_DESIGN, DISK, pose, [C.stroke])
    w = -g
    assert E == pytest.approx(C.force * (C.stroke - s_contact(*pose[:2])), rel=1e-6)
    assert w[1] == pytest.approx(C.force, rel=1e-6)
    assert abs(w[0]) <= 1e-6 * C.force


def test_p_finger_on_axis_hand_wrench_at_the_default_pose_step():
    # left finger extended, right retracted (80 mm away: it never touches the disk)
    w = tool_wrench(P_DESIGN, DISK, (XB, 0.09, 0.0), RES.joint_samples - 1, 0, RES)
    assert w.shape == (2,)  # a disk: no torque axis
    assert w[1] == pytest.approx(C.force, rel=1e-6)
    assert abs(w[0]) <= 1e-6 * C.force


def _p_expected(x):
    e = x - XB
    return C.force * np.array([e / math.sqrt((R + C.r_link) ** 2 - e * e), 1.0])  # F·∇s_contact


@pytest.mark.parametrize("offset", [0.006, -0.01, 0.015])
def test_p_finger_off_axis_hand_wrench_matches_closed_form(offset):
    # exact at the default 10 mm pose step (revision 1's grid differences: 8 % off at 10 mm)
    x, y = XB + offset, 0.09
    w = tool_wrench(P_DESIGN, DISK, (x, y, 0.0), RES.joint_samples - 1, 0, RES)
    expected = _p_expected(x)
    assert np.abs(w - expected).max() <= 1e-6 * np.linalg.norm(expected)


@pytest.mark.parametrize("offset", [0.006, -0.01, 0.015])
def test_p_finger_off_axis_wrench_matches_closed_form(offset):
    x, y = XB + offset, 0.09
    g, _ = left_gradient(P_DESIGN, DISK, (x, y, 0.0), [C.stroke])
    expected = _p_expected(x)
    assert np.linalg.norm(-g - expected) <= 1e-6 * np.linalg.norm(expected)


def test_p_finger_energy_continuous_between_grid_cells():
    ys = np.linspace(0.075, 0.105, 50)  # tip contact sweeps most of the stroke
    poses = np.stack([np.full_like(ys, XB), ys, np.zeros_like(ys)], axis=1)
    E, feas = left_energy(P_DESIGN, DISK, poses, [C.stroke])
    assert feas.all()
    closed = C.force * (C.stroke - np.clip([s_contact(XB, y) for y in ys], 0, C.stroke))
    assert np.ptp(closed) > 0.5 * C.force * C.stroke
    assert np.abs(E - closed).max() <= 0.02 * np.ptp(closed)


# --- case 2: an R finger pushing a disk with the side of its link -------------------
R_DESIGN = SerialDesign("R", 0.08, (0.07,), (0.0,))


def theta_contact(x, y):
    """Joint angle at which the closing (clockwise) link first touches the disk."""
    rho = math.hypot(x - XB, y)
    beta = math.atan2(y, x - XB)
    return beta + math.asin((R + C.r_link) / rho) - math.pi / 2


def grad_theta_contact(x, y):
    """∇θ_contact (rad/m), in closed form: θ = β + asin(ρ₀/ρ) − π/2 with β the bearing
    and ρ the distance of the disk's centre from the joint, ρ₀ = R + r_link."""
    dx, dy = x - XB, y
    rho2 = dx * dx + dy * dy
    rho = math.sqrt(rho2)
    r0 = R + C.r_link
    dbeta = np.array([-dy, dx]) / rho2
    dasin = -r0 / (rho2 * math.sqrt(1.0 - (r0 / rho) ** 2)) * np.array([dx, dy]) / rho
    return dbeta + dasin


def test_r_finger_wrench_is_tau_grad_theta_contact():
    x, y = XB + 0.025, 0.0433
    g, E = left_gradient(R_DESIGN, DISK, (x, y, 0.0), [C.theta_min])
    assert E == pytest.approx(C.torque * (theta_contact(x, y) - C.theta_min), rel=1e-6)
    expected = -C.torque * grad_theta_contact(x, y)
    assert np.linalg.norm(-g - expected) <= 1e-6 * np.linalg.norm(expected)


def test_r_finger_hand_wrench_is_tau_grad_theta_contact():
    x, y = XB + 0.025, 0.0433
    # left finger commanded closed (θ_min, node 0), right one open (θ_max): it points
    # away from the disk and keeps zero energy
    w = tool_wrench(R_DESIGN, DISK, (x, y, 0.0), 0, RES.joint_samples - 1, RES)
    expected = -C.torque * grad_theta_contact(x, y)
    assert np.abs(w - expected).max() <= 1e-6 * np.linalg.norm(expected)


def test_zero_energy_gets_zero_wrench():
    """An object the settled fingers do not touch gets no force, even within a grid step
    of contact (revision 1's differences gave a box-shaped RR hand's object at (0, 0.04)
    E = 0 but fy = −1.20 N)."""
    design = SerialDesign("RR", 0.06, (0.05, 0.045), (-0.2, 0.4))
    square = builtin("T3")
    res = Resolution(joint_samples=12)
    fm = finger_model(design, C, res.joint_samples)
    pose = np.array([[0.0, 0.04, 0.0]])
    for right in (False, True):
        fg = finger_gradients(fm, square, pose, C, res.boundary_iterations, right)
        E, _ = finger_tables(fm, square, pose, np.arange(fm.grid.n_nodes), C, res.boundary_iterations, right)
        rows = fg.node_grad[0]
        zero = E[0] == 0.0
        assert zero.any() and (~zero).any()  # some commands touch, some do not
        assert (fg.grads[rows[zero]] == 0.0).all()
        assert (np.abs(fg.grads[rows[~zero]]).max(axis=1) > 0).all()  # the touching ones push


def test_r_finger_energy_continuous_between_grid_cells():
    # a line through the contact, across many 15-degree joint cells
    t = np.linspace(0.0, 1.0, 50)
    xs = XB + 0.02 + 0.03 * t
    ys = 0.035 + 0.02 * t
    poses = np.stack([xs, ys, np.zeros_like(xs)], axis=1)
    E, feas = left_energy(R_DESIGN, DISK, poses, [C.theta_min])
    assert feas.all()
    closed = C.torque * (np.array([theta_contact(x, y) for x, y in zip(xs, ys)]) - C.theta_min)
    assert np.ptp(closed) > C.torque * math.radians(30)
    assert np.abs(E - closed).max() <= 0.02 * np.ptp(closed)


# --- case 3: ball radii ---------------------------------------------------------------
def test_ball_radius_known_sets():
    cube = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T.astype(float)
    assert ball_radius(cube) == pytest.approx(1.0, abs=1e-9)
    octa = np.vstack([np.eye(3), -np.eye(3)])
    assert ball_radius(octa) == pytest.approx(1 / math.sqrt(3), abs=1e-9)
    simplex = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    assert ball_radius(simplex) == pytest.approx(1 / math.sqrt(3), abs=1e-9)
    assert ball_radius(cube * 2.5) == pytest.approx(2.5, abs=1e-9)
    square = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    assert ball_radius(square) == pytest.approx(1.0, abs=1e-9)


def test_ball_radius_degenerate_sets_are_zero():
    cube = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T.astype(float)
    assert ball_radius(cube + [2.0, 0, 0]) == 0.0  # origin outside
    assert ball_radius(cube + [1.0, 0, 0]) == 0.0  # origin on a facet: not strictly inside
    flat = cube.copy()
    flat[:, 2] = 0.0
    assert ball_radius(flat) == 0.0
    assert ball_radius(np.zeros((5, 3))) == 0.0
    assert ball_radius(np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0]])) == 0.0  # too few
    assert ball_radius(np.full((4, 3), np.nan)) == 0.0


# --- case 4: closed hand cages, open hand does not ------------------------------------
def test_closed_hand_cages_and_open_hand_does_not():
    design = SerialDesign("RR", 0.06, (0.06, 0.05), (0.0, 0.0))
    res = Resolution(joint_samples=12, angle_step=math.radians(15), commands=8)
    ev = field_for(design, DISK, res, C, seed=0, design_id="cage-test")
    grid = ev.field.grid
    i = int(np.argmin(np.abs(grid.xs - 0.0)))
    j = int(np.argmin(np.abs(grid.ys - 0.05)))
    open_c, closed_c = len(ev.field.commands) - 2, len(ev.field.commands) - 1
    assert ev.field.feasible[i, j, 0]
    assert ev.caged[closed_c, i, j, 0]
    assert ev.B[closed_c, i, j, 0] - ev.field.E[closed_c, i, j, 0] > 10 * C.eps_cage
    assert not ev.caged[open_c].any()
