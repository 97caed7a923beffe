"""The manipulation graph of one (design, object) and its four metrics (docs/model.md §11).

A *state* (c, r) is a rest pose r of the energy map E_c of sampled command c where the
object is caged under c. Switching from state (c, r) to command c′ moves the object by
quasi-static motion under c′ from r (:mod:`handopt.families.serial.motion`); the
transition is *safe* when it ends in a state (c′, r′). The graph's strongly connected
sets are the groups of states a hand can move an object between and back, and the
winding of its edges (the walks' θ steps) says how far the object turns on the way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.kernels.collide import palm_clear
from handopt.families.serial.kernels.motion import rest_states, scc_windings, walk_ends
from handopt.families.serial.metrics import MANIPULATION_METRICS
from handopt.families.serial.packing import pack_shape

__all__ = ["MANIPULATION_METRICS", "ManipulationGraph", "manipulation_graph", "manipulation_scores",
           "power_grasps", "state_index"]


@dataclass(frozen=True)
class ManipulationGraph:
    """States and safe transitions of one (design, object).

    Every state at rest pose r has the same transitions (the walks from r under each
    command), so they are stored once per distinct rest pose.

    Attributes
    ----------
    grid : PoseGrid
    command, pose : (S,) int64
        Each state's sampled command (row of the commands array) and rest pose (flat grid
        index), sorted by command, then pose.
    power : (S,) bool
        The state's grasp kind: power (the object rests on the palm) or pinch.
    rests : (R,) int64; rest_of : (S,) int64
        The distinct rest poses (sorted) and each state's index among them.
    indptr, dst, winding : CSR arrays ((R + 1,), (M,), (M,) int64)
        The safe transitions from each rest pose: the state each command switch ends in
        (in command order) and the θ steps the object turned on the way. A state's own
        command leads back to itself.
    component : (S,) int64
        The strongly connected set of each state.
    span : (K,) int64; winds : (K,) bool
        Per set: the largest θ span (steps) unwrapped along its transitions, and whether
        it has a cycle that turns the object by a whole symmetry period.
    """

    grid: PoseGrid
    command: np.ndarray
    pose: np.ndarray
    power: np.ndarray
    rests: np.ndarray
    rest_of: np.ndarray
    indptr: np.ndarray
    dst: np.ndarray
    winding: np.ndarray
    component: np.ndarray
    span: np.ndarray
    winds: np.ndarray

    @property
    def n_states(self) -> int:
        return int(self.command.shape[0])

    def successors(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        """The states one command switch takes ``state`` to, and the θ steps of each."""
        r = self.rest_of[state]
        lo, hi = self.indptr[r], self.indptr[r + 1]
        return self.dst[lo:hi], self.winding[lo:hi]


def power_grasps(shape, palm: float, r_link: float, grid: PoseGrid, poses: np.ndarray) -> np.ndarray:
    """Whether each rest pose (flat indices) is a power grasp: the grid pose one y-step
    below it would put the object into the palm (capsule of radius ``r_link``, m)."""
    i, j, t = np.unravel_index(np.asarray(poses, dtype=np.int64), grid.shape)
    below = np.stack([grid.xs[i], grid.ys[j] - grid.steps[1], grid.thetas[t]], axis=1)
    if not len(below):
        return np.zeros(0, bool)
    return ~palm_clear(*pack_shape(shape), float(shape.L), float(r_link), float(palm), np.ascontiguousarray(below))


def state_index(graph: ManipulationGraph, command, pose) -> np.ndarray:
    """The state index of each (command, pose) pair, −1 where it is no state (a pose
    of −1, an escape, is none)."""
    P = int(np.prod(graph.grid.shape))
    return _lookup(graph.command * P + graph.pose, np.asarray(command, np.int64) * P + np.asarray(pose, np.int64),
                   np.asarray(pose) >= 0)


def _lookup(keys: np.ndarray, want: np.ndarray, valid: np.ndarray) -> np.ndarray:
    if not len(keys):
        return np.full(np.shape(want), -1, np.int64)
    at = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
    return np.where(valid & (keys[at] == want), at, -1)


def manipulation_graph(E: np.ndarray, feasible: np.ndarray, grid: PoseGrid, power_of, eps_cage: float,
                       eps_move: float, states=None) -> ManipulationGraph:
    """The manipulation graph of the sampled commands' energy maps.

    Parameters
    ----------
    E : (C, nx, ny, nt) float64
        Hand energies of the sampled commands (J), +inf at infeasible poses.
    feasible : (nx, ny, nt) bool
    grid : PoseGrid
    power_of : callable
        Flat rest-pose indices (n,) → (n,) bool, whether each is a power grasp
        (:func:`power_grasps` with the design's palm).
    eps_cage, eps_move : float
        Caging threshold and least energy drop of a step (J).
    states : ((S,), (S,)) int64, optional
        The states' commands and poses, when already found (by
        :func:`~handopt.families.serial.kernels.motion.caged_and_rest_states`, which
        shares the caging flood).
    """
    C = E.shape[0]
    nx, ny, nt = grid.shape
    P = nx * ny * nt
    flat = np.ascontiguousarray(E.reshape(C, P), dtype=np.float64)
    if states is None:
        states = rest_states(flat, np.ascontiguousarray(feasible.ravel(), dtype=np.bool_), nx, ny, nt,
                             float(eps_cage), float(eps_move))
    cmd, pose = states
    rests, rest_of = np.unique(pose, return_inverse=True)
    end, wind = walk_ends(flat, nx, ny, nt, rests.astype(np.int64), float(eps_move))
    to = _lookup(cmd * P + pose, np.arange(C)[None, :] * P + end, end >= 0)  # (R, C)
    ok = to >= 0
    indptr = np.concatenate([[0], np.cumsum(ok.sum(axis=1))]).astype(np.int64)
    dst, winding = to[ok].astype(np.int64), wind[ok].astype(np.int64)
    label, span, winds = _components(len(cmd), rest_of.astype(np.int64), indptr, dst, winding)
    power = np.asarray(power_of(pose), dtype=bool) if len(cmd) else np.zeros(0, bool)
    return ManipulationGraph(grid, cmd, pose, power, rests, rest_of.astype(np.int64), indptr, dst, winding,
                             label, span, winds)


def _components(S: int, rest_of, indptr, dst, winding):
    """Strongly connected sets of the states, their θ spans and winding flags, on the
    graph of S state nodes (each into its rest pose's node, θ step 0) and R rest-pose
    nodes (each into the states its switches end in)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    if not S:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool)
    R = len(indptr) - 1
    g_ptr = np.concatenate([np.arange(S + 1), S + indptr[1:]]).astype(np.int64)
    g_dst = np.concatenate([S + rest_of, dst]).astype(np.int64)
    g_wind = np.concatenate([np.zeros(S, np.int64), winding])
    K, label = connected_components(csr_matrix((np.ones(len(g_dst)), g_dst, g_ptr), shape=(S + R, S + R)),
                                    directed=True, connection="strong")
    # a rest-pose node shares its set with the states resting there (each state's own
    # command leads from the node back to it), so every set holds states
    label = label.astype(np.int64)
    span, winds = scc_windings(S + R, g_ptr, g_dst, g_wind, label, int(K))
    return label[:S], span, winds


def manipulation_scores(graph: ManipulationGraph) -> dict:
    """The four :data:`MANIPULATION_METRICS` of a graph (floats; the two flags 0 or 1).

    - ``rest_states``: its states;
    - ``reorientation_range`` (rad): the largest θ span of one strongly connected set,
      capped at 2π (2π when a set turns the object a whole period); 0 for circles;
    - ``continuous_rotation``: some set has a cycle turning the object a whole symmetry
      period (never for circles);
    - ``power_pinch``: some set holds both a power and a pinch state.
    """
    g = graph.grid
    turns = bool(g.period) and g.shape[2] >= 2
    rng = 0.0
    cont = False
    if turns and len(graph.span):
        cont = bool(graph.winds.any())
        rng = 2 * math.pi if cont else min(2 * math.pi, float(graph.span.max()) * float(g.steps[2]))
    both = False
    if graph.n_states:
        K = len(graph.span)
        has_power = np.bincount(graph.component, weights=graph.power, minlength=K) > 0
        has_pinch = np.bincount(graph.component, weights=~graph.power, minlength=K) > 0
        both = bool((has_power & has_pinch).any())
    return {"rest_states": float(graph.n_states), "reorientation_range": rng,
            "continuous_rotation": float(cont), "power_pinch": float(both)}
