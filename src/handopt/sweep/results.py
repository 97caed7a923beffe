"""Reading a results dataset (or one Parquet file of it) for ``rank``, ``plot`` and design lists.

The layout and the part files' stamps are :mod:`handopt.sweep.store`'s; this module only
reads, so any number of readers may run beside a sweep that writes.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from handopt.sweep.store import MANIFEST, REQUIRED_COLUMNS, ResultStore, _short_list, part_stamp

__all__ = ["ResultsError", "read_results"]


class ResultsError(ValueError):
    """A path that holds no readable handopt results; the message is one line and names it."""


def read_results(path) -> pd.DataFrame:
    """All rows of a results directory (or a single Parquet file), in a stable order.

    Raises :class:`ResultsError` for a missing path, an unreadable Parquet file, or one
    without the columns every results file has (:data:`REQUIRED_COLUMNS`)."""
    p = Path(path)
    if not p.exists():
        raise ResultsError(f"{p}: no such results dataset")
    if p.is_dir():
        parts = sorted(p.glob("part-*.parquet"))
        if not parts:
            if not (p / MANIFEST).exists() and any(p.iterdir()):
                raise ResultsError(f"{p}: not a handopt results dataset (no {MANIFEST}, no part files)")
            return pd.DataFrame({c: pd.Series(dtype=object) for c in REQUIRED_COLUMNS})
        manifest = ResultStore(p).manifest()  # None: none (a collection of parts), {}: unreadable
        ours = (manifest or {}).get("config_hash")
        # a part without a hash is from before hashes were kept: the manifest's
        stamps = {x.name: part_stamp(_parquet(pq.read_schema, x).metadata)[0] for x in parts}
        if isinstance(ours, str):
            foreign = [name for name, h in stamps.items() if h not in (None, ours)]
            if foreign:
                n = len(foreign)
                raise ResultsError(
                    f"{p}: {n} part file{'s' * (n > 1)} ({_short_list(foreign)}) {'hold' if n > 1 else 'holds'} "
                    f"results of another config than its {MANIFEST}; move {'them' if n > 1 else 'it'} out of {p}")
        elif manifest is not None and len({h for h in stamps.values() if h is not None}) > 1:
            # a dataset whose manifest is corrupt cannot tell whose parts are its own: name the mix
            configs = {h for h in stamps.values() if h is not None}
            raise ResultsError(f"{p}: its part files hold results of {len(configs)} different configs and its "
                               f"{MANIFEST} cannot tell which are this dataset's; separate them, or re-run the sweep "
                               f"(which rebuilds the manifest from its own parts)")
        df = pd.concat([_read_part(x) for x in parts], ignore_index=True)
    else:
        df = _read_part(p)
    return df.sort_values(["design_id", "object"], kind="stable").reset_index(drop=True)


def _parquet(read, p: Path):
    """``read(p)`` (a pyarrow.parquet reader), its failure a one-line ResultsError."""
    try:
        return read(p)
    except (OSError, pa.ArrowException) as exc:
        why = " ".join(str(exc).split()).replace(f" '{p}'", "").replace(str(p), "the file")  # named once
        raise ResultsError(f"{p}: cannot read it as Parquet: {why[:200]}") from None


def _read_part(p: Path) -> pd.DataFrame:
    t = _parquet(pq.read_table, p)
    missing = [n for n in REQUIRED_COLUMNS if n not in t.column_names]
    if missing:
        what = ("not a handopt results dataset" if {"design_id", "object"} - set(t.column_names) else
                "results of another handopt version (re-run the sweep into a new output)")
        raise ResultsError(f"{p}: {what}: missing column(s) {_short_list(missing, 6)}")
    return t.to_pandas()

