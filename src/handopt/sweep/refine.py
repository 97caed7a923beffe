"""``handopt refine``: better designs than the grid's, by derivative-free search.

From the N best designs of a results dataset, each design's continuous parameters
(:meth:`~handopt.families.base.Family.refine_space`: palm, d_j, φ_j of a serial design;
the constants of a fractal one, depth fixed) are optimised within the config's sample
space at the config's resolution, maximising the family's default metric (H). The
search runs in the unit cube of those bounds (so metres and radians weigh alike) with
scipy.optimize's bounded Nelder–Mead (default) or Powell, from the design itself.
Nelder–Mead was chosen by measurement: at 12 designs per search from the three best of a
510-design sample of the study it raised H ×1.14, ×1.13 and ×1.24, Powell ×1.00, ×1.06 and
×1.00 (Powell spends a small budget on its first line search).

The N searches run side by side: each asks for one design at a time, and every round the
pending designs are scored together by :func:`~handopt.sweep.runner.run_sweep` (one task
per design, ``jobs`` workers) into the output dataset, so every evaluated design is a
result row (nothing is lost) and a re-run replays the searches from the rows already
there (resume). A search depends only on its own evaluations, which do not depend on
the batching, so the results are deterministic (neither optimiser draws random numbers:
``seed`` changes nothing).
"""
from __future__ import annotations

import math
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["OPTIMIZERS", "RefineSummary", "refine", "Search"]

#: The derivative-free optimisers ``--optimizer`` takes (scipy.optimize.minimize methods).
OPTIMIZERS = {"nelder-mead": "Nelder-Mead", "powell": "Powell"}


@dataclass
class Search:
    """One design's search: where it started and the best it found."""

    start: object  # Design
    names: tuple
    lo: np.ndarray
    hi: np.ndarray
    start_score: float = math.nan
    best: object = None
    best_score: float = -math.inf
    evaluations: int = 0
    history: list = field(default_factory=list)  # (design_id, score) in order
    error: str = ""  # why the search stopped early, if it did


@dataclass
class RefineSummary:
    searches: list
    evaluated: int = 0  # designs newly scored (the rest came from the output's rows)
    interrupted: str = ""


class _Batcher:
    """Collects the searches' requests and scores each round's in one sweep."""

    def __init__(self, n_threads, score_batch):
        self.cv = threading.Condition()
        self.waiting = {}
        self.results = {}
        self.alive = n_threads
        self.score_batch = score_batch
        self.error = None

    def ask(self, key, design) -> float:
        with self.cv:
            self.waiting[key] = design
            self.cv.notify_all()
            while key not in self.results and self.error is None:
                self.cv.wait()
            if self.error is not None:
                raise self.error
            return self.results.pop(key)

    def done(self):
        with self.cv:
            self.alive -= 1
            self.cv.notify_all()

    def serve(self):
        while True:
            with self.cv:
                while self.alive and len(self.waiting) < self.alive:
                    self.cv.wait()
                if not self.alive:
                    return
                batch, self.waiting = self.waiting, {}
            try:
                scores = self.score_batch(list(batch.values()))
            except BaseException as exc:  # stop every search; re-raised in serve's caller
                with self.cv:
                    self.error = exc if isinstance(exc, Exception) else RuntimeError(str(exc))
                    self.cv.notify_all()
                raise
            with self.cv:
                self.results.update(zip(batch, scores))
                self.cv.notify_all()


def _initial_simplex(u0: np.ndarray, step: float = 0.1) -> np.ndarray:
    """u0 and one vertex per axis ``step`` away, stepping inward where u0 is near 1."""
    pts = [u0]
    for i in range(len(u0)):
        v = u0.copy()
        v[i] = v[i] + step if v[i] + step <= 1 else v[i] - step
        pts.append(v)
    return np.array(pts)


def refine(cfg, results_rows, out, top: int = 5, budget: int = 20, jobs: int = 1, seed: int = 0,
           optimizer: str = "nelder-mead", progress: bool | None = False, log=None) -> RefineSummary:
    """Refine the ``top`` best designs of ``results_rows`` (a results DataFrame of
    ``cfg``) with ``budget`` evaluations each, into the results dataset ``out``."""
    import pandas as pd
    from scipy.optimize import minimize

    from handopt.families.registry import get
    from handopt.rank import aggregate_designs
    from handopt.sweep.runner import run_sweep
    from handopt.sweep.sampling import sample_designs

    log = log or (lambda msg: print(msg, file=sys.stderr))
    agg = aggregate_designs(results_rows)
    fams = sorted(agg["family"].unique())
    if len(fams) != 1:
        raise ValueError(f"refine ranks one family's designs: the results hold {' and '.join(fams)} designs")
    fam = get(fams[0])
    metric = fam.default_metric
    best = agg.sort_values([metric, "design_id"], ascending=[False, True]).head(top)
    by_id = {d.design_id: d for d in sample_designs(cfg)}
    missing = [i for i in best["design_id"] if i not in by_id]
    if missing:
        raise ValueError(f"design {missing[0]} of the results is not one of the config's designs (results of "
                         f"another config?)")
    searches = []
    for did, score in zip(best["design_id"], best[metric]):
        d = by_id[did]
        space = fam.refine_space(cfg, d)
        if not space:
            raise ValueError(f"design {did} ({d.topology}) has no continuous parameter to refine in this config's "
                             f"sample space")
        names = tuple(space)
        searches.append(Search(d, names, np.array([space[n][0] for n in names]),
                               np.array([space[n][1] for n in names]), float(score), d, float(score)))
    out = Path(out)
    known = dict(zip(agg["design_id"], agg[metric]))  # the starts are scored in the results already
    if out.exists():
        try:
            prev = aggregate_designs(pd.read_parquet(out))
            known.update(zip(prev["design_id"], prev[metric]))
        except (OSError, ValueError, KeyError):
            pass
    summary = RefineSummary(searches)
    first = [True]

    def score_batch(designs):
        todo = [d for d in designs if d.design_id not in known]
        if todo:
            wanted = {d.design_id: d for d in todo}
            s = run_sweep(cfg, out, jobs=jobs, progress=progress, log=log if first[0] else (lambda m: None),
                          select=lambda ds: list(wanted.values()))
            first[0] = False
            if s.interrupted:
                summary.interrupted = s.interrupted
                raise KeyboardInterrupt
            got = aggregate_designs(pd.read_parquet(out)).set_index("design_id")[metric]
            for d in todo:
                known[d.design_id] = float(got.get(d.design_id, math.nan))
            summary.evaluated += len(todo)
        return [known[d.design_id] for d in designs]

    batcher = _Batcher(len(searches), score_batch)

    def run_search(k: int, s: Search):
        span = s.hi - s.lo

        def design_at(u):
            if np.array_equal(u, u0):
                return s.start  # not a rounded copy of it, which would have another id
            x = s.lo + np.clip(u, 0, 1) * span
            return fam.with_params(cfg, s.start, dict(zip(s.names, x.tolist())))

        def objective(u):
            if s.evaluations >= budget:
                return -s.best_score  # the budget is spent: nothing more is scored
            d = design_at(u)
            s.evaluations += 1
            v = batcher.ask(k, d)
            v = -math.inf if math.isnan(v) else v
            s.history.append((d.design_id, v))
            if v > s.best_score:
                s.best, s.best_score = d, v
            return -v

        u0 = np.clip((np.array([s.start.params[n] for n in s.names]) - s.lo) / span, 0, 1)
        opts = {"maxfev": budget, "xatol": 1e-4, "fatol": 1e-9} if optimizer == "nelder-mead" else \
            {"maxfev": budget, "xtol": 1e-4, "ftol": 1e-9}
        if optimizer == "nelder-mead":
            opts["initial_simplex"] = _initial_simplex(u0)
        try:
            minimize(objective, u0, method=OPTIMIZERS[optimizer], bounds=[(0.0, 1.0)] * len(u0), options=opts)
        except Exception as exc:  # noqa: BLE001  (kept on the search and reported; the others go on)
            s.error = f"{type(exc).__name__}: {exc}"
        finally:
            batcher.done()

    threads = [threading.Thread(target=run_search, args=(k, s), daemon=True) for k, s in enumerate(searches)]
    for t in threads:
        t.start()
    try:
        batcher.serve()
    except KeyboardInterrupt:
        summary.interrupted = summary.interrupted or "SIGINT"
        return summary
    for t in threads:
        t.join()
    return summary
