"""The endpoint experiment of the Model W study's Fig. 4A (docs/model.md §11).

A grid of start poses spread over the test box is let go under every sampled command;
each quasi-static walk ends at a rest pose or escapes. The study found that its objects
came to rest in the lowest 10 % of the simulated energy map: the *endpoint energy share*
of a rest pose is ``100 · (E_c(rest) − min E_c) / (max E_c − min E_c)`` (extrema over
the feasible poses of command c's map).

All walks of one command come from one call of the motion kernel
(:func:`handopt.families.serial.kernels.motion.walk_ends`), which shares the walks'
common tails; shares are computed for every (start, command) at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.kernels.motion import ESCAPED, walk_ends

__all__ = ["REST", "ESCAPE", "INFEASIBLE", "OUTCOMES", "Endpoints", "start_grid", "endpoint_experiment",
           "map_extrema", "shares_of"]

#: Outcome codes of one (start, command) run.
REST, ESCAPE, INFEASIBLE = 0, 1, 2
OUTCOMES = ("rest", "escaped", "infeasible start")


def start_grid(grid: PoseGrid, nx: int = 6, ny: int = 5, theta_index: int = 0) -> np.ndarray:
    """An ``nx`` × ``ny`` grid of start poses spread evenly over the test box.

    The box is cut into ``nx`` × ``ny`` equal cells and each cell's centre snapped to the
    nearest grid pose of the test box (so no start sits on the box's rim, where the
    object lies on the palm or beside the hand). All starts share one orientation, the
    grid's ``theta_index``-th (default the first, θ = 0: the object as it is defined, as
    in the study's trajectories, and so that every start and path lies in the one θ
    slice a trajectories figure shows). Feasibility is not checked here: infeasible starts
    are kept, and :func:`endpoint_experiment` reports them.

    Parameters
    ----------
    grid : PoseGrid
    nx, ny : int
        Starts along x and along y.
    theta_index : int
        Orientation index (into ``grid.thetas``) of every start.

    Returns
    -------
    (nx · ny,) int64
        Flat pose indices, x-major (x outer, y inner). On a grid coarser than the start
        grid two cells can snap to the same pose; such duplicates are kept, so the
        experiment always has ``nx · ny`` starts.

    >>> from handopt.config import Resolution
    >>> from handopt.families.serial.grids import pose_grid
    >>> g = pose_grid(Resolution(), 1)
    >>> s = start_grid(g)
    >>> len(s), len(set(s.tolist())), bool(g.test.ravel()[s // g.shape[2]].all())
    (30, 30, True)
    """
    if nx < 1 or ny < 1:
        raise ValueError(f"expected at least one start per axis, got {nx} x {ny}")
    if not 0 <= theta_index < grid.shape[2]:
        raise ValueError(f"theta_index {theta_index} is outside the grid's {grid.shape[2]} orientations")
    ix = np.flatnonzero(grid.test.any(axis=1))
    iy = np.flatnonzero(grid.test.any(axis=0))
    if not len(ix) or not len(iy):
        raise ValueError("the pose grid has no test poses")
    picks = []
    for idx, axis, n in ((ix, grid.xs, nx), (iy, grid.ys, ny)):
        lo, hi = axis[idx[0]], axis[idx[-1]]
        centres = lo + (np.arange(n) + 0.5) * (hi - lo) / n
        # nearest test node; ties go to the node nearer the box centre, so the grid stays
        # mirror-symmetric in x like the hand
        d = np.abs(axis[idx][None, :] - centres[:, None])
        d += 1e-12 * np.abs(axis[idx] - 0.5 * (lo + hi))[None, :]
        picks.append(idx[np.argmin(d, axis=1)])
    _, ny_, nt = grid.shape
    i, j = np.meshgrid(picks[0], picks[1], indexing="ij")
    return ((i.ravel() * ny_ + j.ravel()) * nt + theta_index).astype(np.int64)


@dataclass(frozen=True)
class Endpoints:
    """Outcomes of the endpoint experiment: R starts × K commands.

    Attributes
    ----------
    starts : (R,) int64
        Flat start poses.
    rows : (K,) int64
        Command rows of the maps.
    outcome : (R, K) int8
        :data:`REST`, :data:`ESCAPE` or :data:`INFEASIBLE` (the start pose is infeasible
        under that command: the object overlaps the palm or the open fingers).
    rest : (R, K) int64
        Rest pose (flat index); −1 unless the outcome is REST.
    winding : (R, K) int64
        θ steps the walk turned the object (unwrapped); 0 unless REST.
    share : (R, K) float64
        Endpoint energy share of the rest pose, percent in [0, 100]; NaN unless REST.
    energy : (R, K) float64
        E_c at the rest pose (J); NaN unless REST.
    """

    starts: np.ndarray
    rows: np.ndarray
    outcome: np.ndarray
    rest: np.ndarray
    winding: np.ndarray
    share: np.ndarray
    energy: np.ndarray

    @property
    def runs(self) -> int:
        """Runs from feasible starts (the infeasible ones are no walk)."""
        return int((self.outcome != INFEASIBLE).sum())

    @property
    def moved(self) -> np.ndarray:
        """(R, K) bool: the walk left its start (escaped, or rests elsewhere). A start
        where no finger touches the object lies on a flat plateau of the map and rests
        where it is, which the share statistics alone do not tell apart from a walk that
        slid into a minimum."""
        return (self.outcome == ESCAPE) | ((self.outcome == REST) & (self.rest != self.starts[:, None]))

    def counts(self) -> dict:
        """``{"rest": n, "escaped": n, "infeasible start": n}`` over all (start, command)."""
        return {name: int((self.outcome == k).sum()) for k, name in enumerate(OUTCOMES)}

    def below(self, percent: float = 10.0) -> tuple[float, float]:
        """Shares of runs ending below ``percent`` of the energy range: (of the rest
        endpoints, of all runs from feasible starts), both in percent; NaN when there
        are none."""
        s = self.share[self.outcome == REST]
        low = float((s < percent).sum())
        runs = self.runs
        return (100.0 * low / len(s) if len(s) else float("nan"), 100.0 * low / runs if runs else float("nan"))


def map_extrema(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest finite energy of each map: ``(lo (C,), hi (C,))`` (J); NaN for
    a map with no feasible pose. ``E`` is (C, ...) with +inf at infeasible poses."""
    e = np.asarray(E, dtype=np.float64).reshape(len(E), -1)
    fin = np.isfinite(e)
    with np.errstate(invalid="ignore"):
        lo = np.where(fin, e, np.inf).min(axis=1)
        hi = np.where(fin, e, -np.inf).max(axis=1)
    none = ~fin.any(axis=1)
    lo[none] = hi[none] = np.nan
    return lo, hi


def shares_of(e: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Endpoint energy shares (percent) of energies ``e`` (..., C) on maps with extrema
    ``lo``, ``hi`` (C,); 0 on a flat map, as :func:`~handopt.families.serial.motion.endpoint_share`.

    >>> shares_of(np.array([[0.25, 2.0]]), np.array([0.0, 2.0]), np.array([1.0, 2.0]))
    array([[25.,  0.]])
    """
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(span > 0, 100.0 * (e - lo) / np.where(span > 0, span, 1.0), 0.0)


def endpoint_experiment(maps, starts, rows=None) -> Endpoints:
    """Let the object go from every start under every command and record where it ends.

    Parameters
    ----------
    maps : handopt.families.serial.maps.DesignMaps
    starts : (R,) int
        Flat start poses (e.g. :func:`start_grid`); infeasible ones are allowed and
        reported as :data:`INFEASIBLE`.
    rows : (K,) int, optional
        Command rows; default every sampled command (rows 0 … ``n_sampled`` − 1).

    Returns
    -------
    Endpoints
    """
    starts = np.asarray(starts, dtype=np.int64).ravel()
    rows = np.arange(maps.n_sampled, dtype=np.int64) if rows is None else np.asarray(rows, np.int64).ravel()
    nx, ny, nt = maps.grid.shape
    E = np.ascontiguousarray(maps.field.E[rows].reshape(len(rows), -1), dtype=np.float64)
    R, K = len(starts), len(rows)
    # E is +inf wherever the pose is infeasible under that command; the kernel would
    # step off such a pose (every finite neighbour is lower), so those starts never reach it
    ok_start = np.isfinite(E[:, starts]).T  # (R, K)
    good = np.flatnonzero(ok_start.any(axis=1))
    end = np.full((R, K), ESCAPED, np.int64)
    wind = np.zeros((R, K), np.int64)
    if len(good) and K:
        # the kernel's walk from an infeasible start is garbage but never read: masked below
        end[good], wind[good] = walk_ends(E, nx, ny, nt, starts[good], float(maps.eps_move))
    outcome = np.where(ok_start, np.where(end == ESCAPED, ESCAPE, REST), INFEASIBLE).astype(np.int8)
    at_rest = outcome == REST
    rest = np.where(at_rest, end, -1)
    wind = np.where(at_rest, wind, 0)
    energy = np.full((R, K), np.nan)
    if at_rest.any():
        r, k = np.nonzero(at_rest)
        energy[r, k] = E[k, rest[r, k]]
    lo, hi = map_extrema(E)
    share = np.where(at_rest, shares_of(energy, lo, hi), np.nan)
    return Endpoints(starts, rows, outcome, rest, wind, share, energy)
