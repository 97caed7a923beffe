"""Relative cost of a serial (design, object) pair, for the sweep's progress and order.

Fitted to ``eval_seconds`` of a 510-design sample of the Model W study at the default
resolution (``handopt sweep configs/modelw.yaml --sample 500``: whole finger groups of
every topology, T1–T10, serial revision 2, whose cost revision 3 keeps within a few per
cent): a per-topology factor, of which the finger tables' part is divided among the
designs that share them, times the object's orientations on the pose grid
(:func:`handopt.families.serial.grids.orientations`). The tables are per orientation,
and per orientation the objects cost within a factor 1.5 of each other (the ellipse
most). A three-joint pair costs 9–32 times a one-joint pair (RRR most), a two-joint pair
about twice. No result depends on these numbers.
"""
from __future__ import annotations

__all__ = ["SERIAL_TOPOLOGY_COST", "UNSHARED", "FITTED_GROUP", "FITTED_ORIENTATIONS", "UNIT_SECONDS",
           "serial_pair_cost"]

#: Mean seconds per pair by topology in that run, relative to R (0.053 s). Other
#: resolutions shift these ratios somewhat; the order holds.
SERIAL_TOPOLOGY_COST = {
    "R": 1.0, "P": 0.96, "RR": 2.27, "RP": 2.26, "PR": 1.74, "PP": 1.63,
    "RRR": 31.5, "RRP": 22.0, "RPR": 18.9, "RPP": 14.9, "PRR": 11.0, "PRP": 13.4, "PPR": 9.4, "PPP": 8.7,
}
#: Finger-group size of that run: its five palm widths shared one finger table.
FITTED_GROUP = 5
#: The part of a pair's cost that its group does not share (assembling the hand field,
#: the barrier floods, wrenches and hulls), in the same unit: about 0.025 s per pair for
#: every topology in serial revision 1 (not measured again since), against R's 0.034 s
#: then. The rest is the finger tables, which a group of g palm widths computes once, so
#: a pair of a smaller group costs more (a run cut by ``--limit`` often has single-design
#: groups).
UNSHARED = 0.74
#: Mean orientations per object of that run: T1–T10 on the 15° grid have 1, 1, 6, 12, 8,
#: 4, 12, 12, 24 and 24. Also the count assumed for an object whose own count is not given.
FITTED_ORIENTATIONS = 10.4
#: Seconds of one cost unit (an R pair on one orientation, group of five) in that run:
#: its mean R pair, 0.053 s, spread over the objects' mean orientation count. About
#: 5.1 ms. Other families express their costs in this unit.
UNIT_SECONDS = 0.053 / FITTED_ORIENTATIONS


def serial_pair_cost(topology: str, n_orientations: float, group_size: int = FITTED_GROUP) -> float:
    """Relative cost of one serial pair (dimensionless; R on one orientation, group of
    five, = 1) on an object of ``n_orientations`` grid orientations, its task shared by
    ``group_size`` designs.

    >>> serial_pair_cost("R", 1)
    1.0
    >>> round(serial_pair_cost("RRR", 12, 1), 2)
    1854.48
    """
    f = SERIAL_TOPOLOGY_COST.get(topology, 1.0)
    own = min(UNSHARED, f)
    return (own + (f - own) * FITTED_GROUP / max(1, group_size)) * max(1, n_orientations)
