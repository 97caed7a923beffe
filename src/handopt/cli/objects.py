"""``handopt objects``: the built-in test objects."""
from __future__ import annotations

import click

from handopt.cli.common import emit

__all__ = ["objects"]


@click.command()
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True)
def objects(fmt):
    """List the built-in objects: id, name, shape kind, size L (m), symmetry order.

    L is the largest distance from the centroid to the boundary; the symmetry order is
    0 for a disk (any rotation), k for k-fold rotational symmetry, 1 for none. Give an
    id or a name to --object, or to a config's objects list.
    """
    import pandas as pd

    from handopt.objects import BUILTIN_IDS, builtin

    rows = []
    for i in BUILTIN_IDS:
        shape = builtin(i)
        rows.append({"id": shape.id, "name": shape.name, "kind": _shape_kind(shape), "L_m": float(shape.L),
                     "symmetry_order": int(shape.symmetry_order)})
    emit(pd.DataFrame(rows), fmt)


def _shape_kind(shape) -> str:
    """circle, ellipse, capsule or polygon; a union of several names each, with its count."""
    counts = {"circle": 0 if shape.circles is None else len(shape.circles),
              "ellipse": 0 if shape.ellipses is None else len(shape.ellipses),
              "capsule": 0 if shape.capsules is None else len(shape.capsules),
              "polygon": 0 if shape.poly_offsets is None else max(0, len(shape.poly_offsets) - 1)}
    parts = [(k, n) for k, n in counts.items() if n]
    if len(parts) == 1 and parts[0][1] == 1:
        return parts[0][0]
    return "union of " + ", ".join(f"{n} {k}{'s' * (n > 1)}" for k, n in parts)
