"""Ranking: per-design aggregates of a results dataset (docs/model.md §8)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from handopt.families.registry import FAMILIES, get

__all__ = ["aggregate_designs", "rank", "by_topology", "pareto_front", "families_with", "coverage",
           "expected_objects", "expected_designs", "missing_designs", "default_metric"]


def default_metric(family: str) -> str:
    """The metric ``family`` ranks by when none is asked for (``H`` for serial)."""
    return get(family).default_metric


def aggregate_designs(df: pd.DataFrame) -> pd.DataFrame:
    """One row per design: parameters, mean of each metric over objects, H and H_norm.

    Only a family's own metrics are aggregated for its designs (a fractal design has no
    manipulability, a serial one no stability), so mixed results never average across
    families. ``H`` is the mean manipulability over objects; ``H_norm`` the mean of each
    object's manipulability divided by the best design's on that object in these results.
    """
    frames = []
    for name, sub in df.groupby("family", sort=True):
        if name not in FAMILIES:
            continue  # rows of a family this handopt does not know: nothing to rank them by
        fam = get(name)
        # a dataset of an older model revision lacks the columns added since: rank it by
        # the ones it has
        params = [c for c in fam.param_columns if c in sub.columns]
        metrics = [m for m in fam.metrics if m in sub.columns]
        keys = ["design_id", "family", "topology"]
        g = sub.groupby(keys, sort=False)
        agg = g[list(metrics)].mean()
        agg["n_objects"] = g.size()
        agg["n_errors"] = g["error"].apply(lambda e: int((e != "").sum()))
        agg["valid"] = g["valid"].all()
        agg = fam.aggregate(sub, agg.join(g[params].first()))
        frames.append(agg.reset_index())
    if not frames:
        return pd.DataFrame(columns=["design_id", "family", "topology"])
    return pd.concat(frames, ignore_index=True)


def families_with(designs: pd.DataFrame, metric: str | None = None, pareto: list[str] = ()) -> tuple[dict, dict]:
    """Split aggregated designs by family, keeping the families that have the sort
    ``metric`` (None: each family's own) and every ``pareto`` metric.

    Returns ``({family: its designs, without the other family's empty columns}, {family
    left out: its missing columns})``, both in family order. Raises KeyError (its message
    one line) when no family has them all.
    """
    wanted = list(dict.fromkeys(([metric] if metric else []) + list(pareto)))
    groups = {fam: designs[designs["family"] == fam] for fam in sorted(designs["family"].unique())}
    subs = {fam: rows.dropna(axis=1, how="all") for fam, rows in groups.items()}
    missing = {fam: [c for c in wanted if c not in sub.columns] for fam, sub in subs.items()}
    for fam, rows in groups.items():  # a metric of its own that no valid design has (invalid ones score 0)
        live = rows[rows["valid"].astype(bool)] if "valid" in rows.columns else rows
        live = live if len(live) else rows
        blank = [c for c in wanted if c in get(fam).design_columns() and c in rows.columns and live[c].isna().all()]
        if blank:
            raise KeyError(_not_computed(blank[0], fam))
    keep = {fam: sub for fam, sub in subs.items() if not missing[fam]}
    if not keep:
        def metrics_of(fam, sub):
            skip = set(get(fam).param_columns) | {"design_id", "family", "topology", "n_objects", "valid"}
            return ", ".join(c for c in sub.columns if c not in skip)

        have = "; ".join(f"{fam}: {metrics_of(fam, sub)}" for fam, sub in subs.items())
        nowhere = [c for c in wanted if all(c in m for m in missing.values())]
        if metric in nowhere:
            raise KeyError(f"metric {metric!r} is not a {' or '.join(subs)} metric (have {have})")
        if nowhere:
            raise KeyError(f"--pareto: unknown metric(s) {', '.join(nowhere)} (have {have})")
        raise KeyError(f"no family has all of {', '.join(wanted)} (have {have})")
    return keep, {fam: m for fam, m in missing.items() if m}


def _not_computed(metric: str, family: str) -> str:
    """The one-line reason a ``family`` metric has no value in a results dataset."""
    setting = get(family).optional_metrics.get(metric)
    why = f" (a sweep with {setting} leaves it out)" if setting else ""
    return f"metric {metric!r} has no value for any {family} design in these results{why}; rank by another metric"


def coverage(designs: pd.DataFrame, family: str, expected: int | None = None) -> tuple[list[str], pd.Series]:
    """What a ranking of one family's aggregated designs should say about its coverage.

    A design's means are over the objects it has results for, failed evaluations left
    out. Returns one-line notes (designs with fewer good objects than ``expected``, or
    than the best-covered design; designs with failed evaluations; designs with no good
    evaluation at all, which have no score to rank) and the per-design mask of those
    with fewer good objects.
    """
    good = designs["n_objects"] - designs["n_errors"]
    full = expected or int(designs["n_objects"].max())
    short = good < full
    notes = []
    k = int(short.sum())
    if k:
        notes.append(f"{k} of {len(designs)} {family} designs {'has' if k == 1 else 'have'} good "
                     f"results on fewer objects than {full} (a sweep not yet finished, or failed evaluations); "
                     f"their means are over the objects they have (columns n_objects, n_errors)")
    failed = int((designs["n_errors"] > 0).sum())
    unranked = int((good == 0).sum())
    if failed:
        notes.append(f"{failed} {family} design{'s' * (failed > 1)} had failed evaluations"
                     + (f"; {unranked} had no evaluation that succeeded, so no score and no rank" if unranked else ""))
    return notes, short


def expected_objects(path) -> int | None:
    """How many objects each design of a results directory is to be evaluated on (its
    manifest's object list), or None for a single file or a missing manifest."""
    from pathlib import Path

    from handopt.sweep.store import ResultStore

    if not Path(path).is_dir():
        return None
    objects = (ResultStore(path).manifest() or {}).get("objects")
    return len(objects) if isinstance(objects, list) and objects else None


def expected_designs(path) -> int | None:
    """How many designs the config of a results directory has (its manifest's
    ``designs_total``), or None for a single file or a manifest without it."""
    from pathlib import Path

    from handopt.sweep.store import ResultStore

    if not Path(path).is_dir():
        return None
    total = (ResultStore(path).manifest() or {}).get("designs_total")
    return total if isinstance(total, int) and not isinstance(total, bool) and total > 0 else None


def missing_designs(df: pd.DataFrame, expected: int | None) -> str | None:
    """A one-line note when fewer designs than ``expected`` (the config's, see
    :func:`expected_designs`) have any row in the results ``df``, else None.

    Designs without a single row are in no aggregate, so :func:`coverage` cannot see them.
    """
    if not expected:
        return None
    have = int(df["design_id"].nunique())
    if have >= expected:
        return None
    return (f"{have} of {expected} designs have results; {expected - have} "
            f"{'has' if expected - have == 1 else 'have'} none yet (an unfinished sweep: re-run it to resume; "
            f"a sweep with --limit, --sample or --designs has only the designs it chose)")


def rank(designs: pd.DataFrame, metric: str, top: int | None = None, family: str | None = None,
         topology: str | None = None) -> pd.DataFrame:
    """Designs sorted by ``metric`` (descending; ties by design_id), filtered."""
    d = designs
    if family:
        d = d[d["family"] == family]
    if topology:
        d = d[d["topology"].str.upper() == topology.upper()]
    if metric not in d.columns:
        raise KeyError(metric)
    d = d[d[metric].notna()]
    d = d.sort_values([metric, "design_id"], ascending=[False, True], kind="stable")
    norm = ["H_norm"] if "H_norm" in d.columns and metric != "H_norm" else []
    lead = ["design_id", "family", "topology", metric] + norm
    d = d[lead + [c for c in d.columns if c not in lead]]
    return d.head(top) if top else d


def by_topology(designs: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Per topology: count, best and median of ``metric``, and the best design's id."""
    d = designs[designs[metric].notna()]
    rows = []
    for (fam, topo), g in d.groupby(["family", "topology"], sort=False):
        best = g.sort_values([metric, "design_id"], ascending=[False, True]).iloc[0]
        rows.append({"family": fam, "topology": topo, "count": len(g), "best": float(best[metric]),
                     "median": float(g[metric].median()), "mean": float(g[metric].mean()),
                     "best_design": best["design_id"]})
    out = pd.DataFrame(rows, columns=["family", "topology", "count", "best", "median", "mean", "best_design"])
    return out.sort_values(["best", "topology"], ascending=[False, True], kind="stable").reset_index(drop=True)


def pareto_front(designs: pd.DataFrame, metrics: list[str]) -> np.ndarray:
    """Boolean mask of designs not dominated on ``metrics`` (all maximised)."""
    X = designs[metrics].to_numpy(float)
    ok = ~np.isnan(X).any(axis=1)
    mask = np.zeros(len(X), bool)
    idx = np.flatnonzero(ok)
    for i in idx:
        others = X[idx]
        dominated = ((others >= X[i]).all(axis=1) & (others > X[i]).any(axis=1)).any()
        mask[i] = not dominated
    return mask
