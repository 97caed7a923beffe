"""Relative cost of a (design, object) pair: the unit the sweep's progress display counts.

A sweep runs its longest tasks first (three-joint fingers), and in the Model W study a
three-joint pair costs about six times a one- or two-joint pair. A bar that counts pairs
predicts the finish 1.3–1.6× too late for most of the run. The display
(:mod:`handopt.sweep.progress`) counts these cost units instead, so its percentage and
remaining time are of the work, not of the pairs.

The model is fitted to the full Model W run at the default resolution (``eval_seconds``
of its 62,500 rows): a per-topology factor, of which the finger tables' part is divided
among the designs that share them, times the number of the object's orientations on the
pose grid (:func:`handopt.families.serial.grids.orientations`). The
tables are per orientation, and per orientation the objects cost within a factor 1.5 of
each other (the ellipse most).

Fractal pairs cost by tree depth, per orientation of the object as well
(:data:`FRACTAL_ORIENTATION_SECONDS`, in the same unit through :data:`UNIT_SECONDS`).
Besides pacing the display, the estimate orders a sweep's tasks longest first (:func:`handopt.sweep.runner.plan_tasks`); no result depends on it.
"""
from __future__ import annotations

from handopt.families.serial.grids import orientations

__all__ = ["SERIAL_TOPOLOGY_COST", "UNSHARED", "FITTED_GROUP", "FITTED_ORIENTATIONS", "UNIT_SECONDS",
           "FRACTAL_ORIENTATION_SECONDS", "FRACTAL_DEEPER", "pair_cost", "task_cost",
           "fractal_depth", "object_orientations"]

#: Mean seconds per pair by topology in the full Model W run (2 workers, commit 2cc5010),
#: relative to R. Other resolutions shift these ratios somewhat; the order holds.
SERIAL_TOPOLOGY_COST = {
    "R": 1.0, "P": 0.96, "RR": 1.45, "RP": 1.54, "PR": 1.21, "PP": 1.12,
    "RRR": 7.3, "RRP": 7.5, "RPR": 7.0, "RPP": 7.3, "PRR": 5.8, "PRP": 6.0, "PPR": 3.8, "PPP": 3.2,
}
#: Finger-group size of that run: its five palm widths shared one finger table.
FITTED_GROUP = 5
#: The part of a pair's cost that its group does not share (assembling the hand field,
#: the barrier floods, wrenches and hulls), in the same unit: about 0.025 s per pair for
#: every topology in the full run at f303d1f, where an R pair took 0.034 s. The rest is
#: the finger tables, which a group of g palm widths computes once, so a pair of a smaller
#: group costs more (a run cut by ``--limit`` often has single-design groups).
UNSHARED = 0.74

#: Mean orientations per object of that run: T1–T10 on the 15° grid have 1, 1, 6, 12, 8,
#: 4, 12, 12, 24 and 24 (:func:`handopt.families.serial.grids.orientations`). Also the count assumed
#: for an object whose own count is not given.
FITTED_ORIENTATIONS = 10.4
#: Seconds of one cost unit (an R pair on one orientation, group of five) in the full run:
#: its mean R pair, 0.034 s, spread over the objects' mean orientation count, since
#: :func:`pair_cost` multiplies by the orientations. About 3.3 ms, not 0.034 s.
UNIT_SECONDS = 0.034 / FITTED_ORIENTATIONS

#: Seconds per fractal pair and object orientation, by tree depth: the default design
#: over T1–T10 at the default test poses (three offsets per orientation), one process,
#: at f09adc6 (the compiled solver): 0.062, 0.083, 0.39 and 1.24 s per pair over the
#: objects' 104 orientations. A pair's time follows its object's orientation count, as a
#: serial pair's does (T1 and T2, one orientation: under 0.1 s at depth 4; T9 and T10,
#: 24: 2.5–3 s). Rough against the serial unit, the two having been timed in different
#: runs; other ``fractal_offsets`` or ``fractal_angle_step`` than the defaults change
#: every fractal pair alike, which keeps their order among themselves but not their
#: weight against serial pairs.
FRACTAL_ORIENTATION_SECONDS = {1: 0.0060, 2: 0.0080, 3: 0.038, 4: 0.119}
#: Deeper trees than measured: three times per level, as from depth 3 to 4.
FRACTAL_DEEPER = 3.0


def _fractal_seconds(depth: int) -> float:
    top = max(FRACTAL_ORIENTATION_SECONDS)
    if depth > top:
        return FRACTAL_ORIENTATION_SECONDS[top] * FRACTAL_DEEPER ** (depth - top)
    return FRACTAL_ORIENTATION_SECONDS.get(max(depth, 1), FRACTAL_ORIENTATION_SECONDS[1])


def pair_cost(family: str, topology: str, n_orientations: float, group_size: int = FITTED_GROUP, *,
              depth: int | None = None) -> float:
    """Relative cost of one (design, object) pair (dimensionless, R on a disk = 1).

    Parameters
    ----------
    family, topology : str
        The design's.
    n_orientations : float
        The object's orientations on the serial pose grid.
    group_size : int
        The number of designs in the pair's sweep task, which share its finger tables
        (serial only).
    depth : int, optional
        A fractal design's tree depth ``n``; without it a fractal pair counts as depth 1.
        A fractal pair's cost is its depth's per orientation, times the orientations.
    """
    if family != "serial":
        return _fractal_seconds(1 if depth is None else int(depth)) / UNIT_SECONDS * max(1, n_orientations)
    f = SERIAL_TOPOLOGY_COST.get(topology, 1.0)
    own = min(UNSHARED, f)
    return (own + (f - own) * FITTED_GROUP / max(1, group_size)) * max(1, n_orientations)


def fractal_depth(design) -> int | None:
    """A design's tree depth for :func:`pair_cost` (None for a serial design)."""
    return int(design.params["n"]) if design.family == "fractal" else None


def task_cost(designs, keys, counts: dict | None = None) -> float:
    """Estimated cost of a sweep task: every pair of ``designs`` × object ``keys``.

    ``counts`` maps an object key to its orientations on the pose grid
    (:func:`object_orientations`); an object not in it counts :data:`FITTED_ORIENTATIONS`.
    """
    counts = counts or {}
    return sum(pair_cost(d.family, d.topology, counts.get(k, FITTED_ORIENTATIONS), len(designs),
                         depth=fractal_depth(d)) for d in designs for k in keys)


def object_orientations(objects: dict, angle_step: float) -> dict:
    """Object key → its orientations on the serial pose grid of θ step ``angle_step``."""
    return {k: orientations(getattr(s, "symmetry_order", 1), angle_step) for k, s in objects.items()}
