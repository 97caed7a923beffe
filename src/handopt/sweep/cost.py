"""Relative cost of a (design, object) pair: the unit the sweep's progress display counts.

A sweep runs its longest tasks first (three-joint fingers), and in the Model W study a
three-joint pair costs about six times a one- or two-joint pair. A bar that counts pairs
predicts the finish 1.3–1.6× too late for most of the run. The display
(:mod:`handopt.sweep.progress`) counts these cost units instead, so its percentage and
remaining time are of the work, not of the pairs.

The model is fitted to the full Model W run at the default resolution (``eval_seconds``
of its 62,500 rows): a per-topology factor, of which the finger tables' part is divided
among the designs that share them, times the number of the object's orientations on the
pose grid (:func:`handopt.model.grids.orientations`). The
tables are per orientation, and per orientation the objects cost within a factor 1.5 of
each other (the ellipse most). It only paces the display; no result depends on it.
"""
from __future__ import annotations

__all__ = ["SERIAL_TOPOLOGY_COST", "UNSHARED", "FITTED_GROUP", "pair_cost"]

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


def pair_cost(family: str, topology: str, n_orientations: int, group_size: int = FITTED_GROUP) -> float:
    """Relative cost of one (design, object) pair (dimensionless, R on a disk = 1).

    ``group_size`` is the number of designs in the pair's sweep task, which share its
    finger tables. Fractal designs, which this model was not fitted to, count 1 per pair.
    """
    if family != "serial":
        return 1.0
    f = SERIAL_TOPOLOGY_COST.get(topology, 1.0)
    own = min(UNSHARED, f)
    return (own + (f - own) * FITTED_GROUP / max(1, group_size)) * max(1, n_orientations)
