"""Design lists: sweep only the designs of a config that a table names (``sweep --designs``).

A list names designs by family, topology and parameters, as the rows of
``handopt rank --format csv`` (or ``json``) and of a results dataset do. A row names the
design whose parameters all lie within ``TOLERANCE`` of its own (SI units, relative above
1; design ids round to 1e-6 too, docs/model.md §1). Design ids alone are accepted
too, but they only match a config with the same model settings: a design's id depends on
the resolution, its parameters do not. That is what makes a two-stage study work: rank a
coarse sweep, then sweep the study's own config on the coarse winners. The rows that
sweep writes are those the full study writes for the same designs, so the rest of the
study can be added later by re-running without the list (resume).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from handopt.families.base import Design
from handopt.families.registry import FAMILIES, family_of_topology

__all__ = ["SelectionError", "read_design_list", "select_designs", "TOLERANCE"]

#: Largest difference between a listed parameter and the design's, in its SI unit (m,
#: rad), relative for values above 1 (stiffnesses, forces): far above the rounding of a
#: CSV or a 15-digit JSON, far below any sampled spacing.
TOLERANCE = 1e-6


class SelectionError(ValueError):
    """An unreadable or unmatched design list (its ``str()`` names the file and row)."""


def read_design_list(path) -> tuple[pd.DataFrame, int]:
    """The table of a design list file, and the file line (or record number) of its row 0.

    ``path`` is a CSV file (``rank --format csv``), a JSON list of records
    (``rank --format json``), or a Parquet file or results directory.
    """
    p = Path(path)
    if not p.exists():
        raise SelectionError(f"{p}: no such file")
    try:
        if p.is_dir():
            from handopt.sweep.results import read_results

            return read_results(p), 0
        suffix = p.suffix.lower()
        if suffix == ".json":
            return pd.read_json(p, orient="records", dtype=False), 1
        if suffix in (".parquet", ".pq"):
            return pd.read_parquet(p), 0
        return pd.read_csv(p, comment="#", skip_blank_lines=True), 2  # line 1 is the header
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise SelectionError(f"{p}: cannot read a design list: {' '.join(str(exc).split())}") from None


def _row_key(row: dict, needed: dict, where: str) -> tuple:
    topo = str(row["topology"]).strip()
    fam = row.get("family")
    if fam is None or (isinstance(fam, float) and math.isnan(fam)):
        # no family column: the family whose topology it is; an unknown one is reported unmatched
        fam = family_of_topology(topo) or next(iter(FAMILIES))
    fam = str(fam).strip()
    if fam not in FAMILIES:
        raise SelectionError(f"{where}: family {fam!r} is not {' or '.join(FAMILIES)}")
    names = needed.get((fam, topo))
    if names is None:
        return fam, topo, None  # no such topology in the config: reported as unmatched
    params = []
    for c in names:
        v = row.get(c)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            raise SelectionError(f"{where}: no value for {c}, which {fam} {topo} designs have")
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise SelectionError(f"{where}: {c} = {v!r} is not a number") from None
        params.append((c, v))
    return fam, topo, tuple(params)


def _describe(key: tuple) -> str:
    fam, topo, params = key
    vals = ", ".join(f"{c}={v:.6g}" for c, v in params) if params else ""
    return f"{fam} {topo}" + (f" ({vals})" if vals else "")


def select_designs(designs: list[Design], table: pd.DataFrame, source: str = "design list",
                   first_line: int = 0) -> list[Design]:
    """The designs of ``designs`` (a config's, in its order) that ``table`` names.

    Rows are matched by family, topology and the family's parameters (each within
    ``TOLERANCE``, the closest design if several) when the table has a ``topology``
    column, else by ``design_id``. A row may repeat. Raises
    :class:`SelectionError` when the table is empty, lacks both, or names a design the config
    does not sample (the message gives ``source``, the row's line and how many missed).
    """
    if table.empty:
        raise SelectionError(f"{source}: the list names no designs")
    by_params = "topology" in table.columns
    if not by_params and "design_id" not in table.columns:
        raise SelectionError(f"{source}: a design list needs a topology column (with the parameters) "
                             f"or a design_id column; have: {', '.join(map(str, table.columns))}")
    if by_params:
        groups = {}
        for d in designs:
            groups.setdefault((d.family, d.topology), []).append(d)
        needed = {key: tuple(c for c in FAMILIES[key[0]].param_columns if c in ds[0].params)
                  for key, ds in groups.items()}
        values = {key: np.array([[d.params[c] for c in needed[key]] for d in ds], float)
                  for key, ds in groups.items()}
    else:
        index = {d.design_id: d for d in designs}
    table = table.reset_index(drop=True)
    if "design_id" in table.columns:  # a results dataset has a row per object: match each design once
        table = table.drop_duplicates("design_id")
    wanted, missed = set(), []
    for i, row in zip(table.index, table.to_dict(orient="records")):
        where = f"{source}: {'line' if first_line else 'row'} {i + first_line}"
        d = None
        if by_params:
            key = _row_key(row, needed, where)
            if key[2] is not None:
                want = np.array([v for _, v in key[2]])
                gap = (np.abs(values[key[:2]] - want) / np.maximum(1.0, np.abs(want))).max(axis=1)
                best = int(np.argmin(gap))
                d = groups[key[:2]][best] if gap[best] <= TOLERANCE else None
        else:
            key = str(row["design_id"]).strip()
            d = index.get(key)
        if d is None:
            missed.append((where, key))
        else:
            wanted.add(d.design_id)
    if missed:
        where, key = missed[0]
        what = _describe(key) if by_params else f"design_id {key}"
        hint = ("a list from `handopt rank` on a sweep of the same families, seed and parameter space "
                "matches at any resolution") if by_params else \
            "design ids depend on the resolution; give the topology and parameter columns to match across resolutions"
        raise SelectionError(f"{where}: {what} is not a design of this config ({len(missed)} of {len(table)} "
                             f"listed designs are not); {hint}")
    return [d for d in designs if d.design_id in wanted]
