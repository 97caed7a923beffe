"""``handopt score``: one design's per-object metrics and its summary, without a sweep.

The rows are those a sweep of a config holding the design writes (the same evaluation,
:func:`handopt.sweep.tasks.evaluate_task`, on the same settings), so a refined or
hand-made design's score is reproducible here.
"""
from __future__ import annotations

import pandas as pd

from handopt.families.registry import get
from handopt.inspection import InspectError, default_config, load_shape, parse_design
from handopt.sweep.tasks import evaluate_task, resolve_objects

__all__ = ["score_design", "design_summary"]


def _objects(cfg, keys: list[str] | None) -> list:
    known = resolve_objects(cfg)
    if not keys:
        return list(known.items())
    out = []
    for k in keys:
        try:
            out.append((k, known[k]) if k in known else (k, load_shape(k)))
        except InspectError as exc:
            raise InspectError(str(exc).replace("--object", "--objects", 1)) from None
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise InspectError(f"--objects: {', '.join(dup)} given more than once")
    return out


def score_design(design_text: str, cfg=None, objects: list[str] | None = None, jobs: int = 1) -> pd.DataFrame:
    """One result row per object for the design (JSON or a design_id of ``cfg``).

    Parameters
    ----------
    design_text : str
        As ``inspect --design``.
    cfg : Config or None
        Resolution, constants and seed (None: the defaults, seed 0).
    objects : list of str or None
        Object keys (built-in ids or names, object files, or the config's own keys);
        None: the config's objects.
    jobs : int
        Worker processes over the objects (the rows do not depend on it).
    """
    design = parse_design(design_text, cfg)
    cfg = cfg or default_config()
    objs = _objects(cfg, objects)
    fam = get(design.family)
    settings = {fam.name: fam.settings(cfg)}
    if jobs <= 1 or len(objs) <= 1:
        rows = evaluate_task([design], objs, settings)
    else:
        from joblib import Parallel, delayed

        parts = Parallel(n_jobs=min(jobs, len(objs)), backend="loky")(
            delayed(evaluate_task)([design], [o], settings) for o in objs)
        rows = [r for p in parts for r in p]
    return pd.DataFrame(rows)


def design_summary(rows: pd.DataFrame) -> dict:
    """The design's aggregate over its objects (as ``rank`` computes it: H for serial
    designs), without ``H_norm``, which normalises by the best design in a set of
    results and so says nothing about one design alone."""
    from handopt.rank import aggregate_designs

    agg = aggregate_designs(rows).drop(columns=["H_norm"], errors="ignore")
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in agg.iloc[0].to_dict().items()}

