"""``handopt optimize``: a multi-fidelity study (successive halving over resolutions).

Every design of the config is scored at the coarsest level; at each finer level a
shortlist of the previous level's best is scored again; the last level is the config's
own resolution, so its rows are exactly the rows a full sweep writes for those designs
(docs/model.md §12). Each level is an ordinary results dataset (the last one is ``out``,
the others beside it), written by :func:`handopt.sweep.runner.run_sweep`, so a level
resumes after an interrupt and ``rank`` reads any of them.

**The shortlist rule** (no constant fitted to a study): level ℓ of L (ℓ ≥ 1) first
takes the previous level's top ``n = 4K · 2^(L−1−ℓ)`` designs (``K`` = the winners
wanted: 4K at the last level, twice that at the one before, ...), scores them, and finds
how deep in the previous level's ranking its own top K reach, ``depth``; while
``depth > n / 2`` (the winners reach into the lower half of the shortlist, so more may
lie beyond it) and designs remain, it grows ``n`` to ``MARGIN · depth`` (the smallest
list the winners found so far would clear; MARGIN = 2) and scores the newly promoted ones;
when the previous level has scored fewer than ``n`` designs, it first grows that level's
shortlist (and so on back to level 0). Once the last level has settled, the final top K
are checked against every earlier level: where they reach below the top 1/MARGIN of
level ℓ's shortlist in level ℓ − 1's ranking (two adjacent levels can agree while the
winners lie deep in an earlier list), level ℓ's shortlist grows to MARGIN times that
depth and the levels after it settle again. A shortlist is therefore sized by the
measured agreement between levels, and halves from level to level only where they agree.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handopt.sweep.sampling import sample_designs

__all__ = ["Level", "OptimizeSummary", "optimize", "level_resolutions", "level_path", "MARGIN"]

#: The winners must lie in the top 1/MARGIN of a shortlist for it to stop growing.
MARGIN = 2

@dataclass
class Level:
    """One level of an optimisation: its resolution, output and what it scored."""

    index: int
    resolution: object
    path: Path
    evaluated: int = 0
    rounds: list = field(default_factory=list)  # (shortlist size, depth of the winners)
    # (shortlist size, depth in the level before's list of the final winners): the
    # final-winner checks that grew this level's shortlist
    checks: list = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class OptimizeSummary:
    levels: list
    top: list  # the final level's top designs (design_id, topology, H)
    interrupted: str = ""
    errors: int = 0


def level_resolutions(res, family, n_levels: int = 3) -> list:
    """Resolutions from coarse to the config's own (last), for designs of ``family``.

    Level ℓ of L coarsens the config's resolution by s = 2^((L − 1 − ℓ)/(L − 1)) in the
    fields ``family``'s scores depend on (:meth:`~handopt.families.base.Family.coarsen_resolution`;
    the serial family: joint samples ÷ s, pose and angle steps × s and more, see
    docs/model.md §12; the fractal family: its test poses' angle step × s). Fields the
    family does not use stay the config's, so its designs' ids at a level change only
    with what that level coarsens.
    """
    out = []
    for lv in range(n_levels):
        s = 2.0 ** ((n_levels - 1 - lv) / max(n_levels - 1, 1))
        out.append(res if lv == n_levels - 1 else family.coarsen_resolution(res, s, lv == 0))
    return out


def level_path(out: Path, index: int, n_levels: int) -> Path:
    """Where level ``index`` is written: ``out`` itself for the last, else
    ``<out stem>.level<i><suffix>`` beside it."""
    out = Path(out)
    if index == n_levels - 1:
        return out
    return out.with_name(f"{out.stem}.level{index}{out.suffix or ''}")


def _scores(path: Path, designs: list, metric: str) -> np.ndarray:
    """``metric`` (a family's default, H for serial designs) of each design in
    ``designs`` at one level (NaN if absent)."""
    import pandas as pd

    from handopt.rank import aggregate_designs

    df = pd.read_parquet(path)
    agg = aggregate_designs(df).set_index("design_id")
    return np.array([float(agg[metric].get(d.design_id, math.nan)) for d in designs])


def _order(scores: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``positions`` sorted by score, best first; ties (and NaN, last) by position."""
    s = np.where(np.isnan(scores), -np.inf, scores)
    return positions[np.lexsort((positions, -s))]


def _depth(ranked: np.ndarray, winners: np.ndarray) -> int:
    """The deepest (1-based) rank in ``ranked`` of any of ``winners`` (0 if none)."""
    rank = {int(p): k + 1 for k, p in enumerate(ranked)}
    return max((rank[int(p)] for p in winners), default=0)


def optimize(cfg, out, jobs: int = 1, top: int = 10, n_levels: int = 3, overwrite: bool = False,
             progress: bool | None = None, log=None, select=None) -> OptimizeSummary:
    """Run the multi-fidelity study of ``cfg`` into ``out`` (and its level datasets).

    ``select`` restricts the config's designs as ``run_sweep``'s does (e.g. a sample).
    Raises what :func:`~handopt.sweep.runner.run_sweep` raises; returns early (with
    ``interrupted`` set) when a level is interrupted.
    """
    from handopt.sweep.runner import config_warnings, run_sweep

    log = log or (lambda msg: print(msg, file=sys.stderr))
    from handopt.families.registry import get

    families = sorted({d.family for d in sample_designs(cfg)})
    if len(families) != 1:
        raise ValueError(f"optimize ranks one family's designs by its own metric: the config has "
                         f"{' and '.join(families)} designs (optimize a config of one family)")
    family = get(families[0])
    metric = family.default_metric
    ress = level_resolutions(cfg.resolution, family, n_levels)
    cfgs = [cfg.model_copy(update={"resolution": r}) for r in ress]
    base = sample_designs(cfgs[-1])
    keep = np.arange(len(base))
    if select is not None:
        chosen = {d.design_id for d in select(base)}
        keep = np.array([i for i, d in enumerate(base) if d.design_id in chosen], dtype=np.int64)
    per_level = [sample_designs(c) for c in cfgs]  # the same designs, in the same order, per level
    levels = [Level(i, r, level_path(Path(out), i, n_levels)) for i, r in enumerate(ress)]
    summary = OptimizeSummary(levels, [])
    scored = [np.zeros(0, np.int64) for _ in levels]  # positions each level has scored

    class _Stop(Exception):
        pass

    def run(lv: Level, positions) -> None:
        new = np.setdiff1d(positions, scored[lv.index])
        if not len(new):
            return
        designs = per_level[lv.index]
        wanted = {designs[i].design_id for i in new}
        # --overwrite replaces another config's results once per level, not the rounds before
        s = run_sweep(cfgs[lv.index], lv.path, jobs=jobs, overwrite=overwrite and not len(scored[lv.index]),
                      progress=progress, log=log, select=lambda ds: [d for d in ds if d.design_id in wanted],
                      warn=False)
        lv.seconds += s.seconds
        summary.errors += s.errors
        if s.interrupted:
            summary.interrupted = s.interrupted
            raise _Stop
        scored[lv.index] = np.union1d(scored[lv.index], new)
        lv.evaluated = len(scored[lv.index])

    def ranking(index: int) -> np.ndarray:
        pos = scored[index]
        return _order(_scores(levels[index].path, [per_level[index][i] for i in pos], metric), pos)

    def ensure(index: int, n: int) -> np.ndarray:
        """Level ``index`` scores the previous level's top ``n``, the previous level first
        growing to ``n`` designs where it has fewer (so a shortlist that proves too short
        reaches back). Returns the previous level's ranking."""
        prev = ranking(index - 1)
        if n > len(prev) and index - 1 >= 1 and len(prev) < len(keep):
            log(f"handopt: level {index - 1}: growing its shortlist to {min(n, len(keep))} for level {index}")
            ensure(index - 1, n)
            prev = ranking(index - 1)
        log(f"handopt: level {index} of {n_levels - 1}: the previous level's top {min(n, len(prev))} of "
            f"{len(prev)} at {family.describe_resolution(levels[index].resolution)}")
        run(levels[index], prev[:n])
        return prev

    def settle(lv: Level) -> None:
        """Grow level ``lv``'s shortlist until its top K sit in the top 1/MARGIN of it."""
        n = min(len(keep), 2 * MARGIN * top * 2 ** (n_levels - 1 - lv.index))
        while True:
            prev = ensure(lv.index, n)
            promoted = prev[:n]
            fine = _order(_scores(lv.path, [per_level[lv.index][i] for i in promoted], metric), promoted)
            depth = _depth(prev, fine[:top])
            lv.rounds.append((len(promoted), depth))
            if depth <= len(promoted) / MARGIN or len(promoted) >= len(keep):
                return
            n = min(len(keep), MARGIN * depth)
            log(f"handopt: level {lv.index}: its top {top} reach rank {depth} of the previous level's "
                f"{len(promoted)}: promoting {n}")

    def shallow_level() -> tuple[int, int, int]:
        """The first level ℓ ≥ 1 whose shortlist the final top K do not clear (they reach
        below its top 1/MARGIN in level ℓ − 1's ranking), its shortlist size and that
        depth; (0, 0, 0) when every level agrees."""
        final = ranking(n_levels - 1)[:top]
        for index in range(1, n_levels - 1):
            depth = _depth(ranking(index - 1), final)
            n = len(scored[index])
            if depth > n / MARGIN and n < len(keep):
                log(f"handopt: the final top {top} reach rank {depth} of level {index - 1}'s list, below the "
                    f"top half of level {index}'s shortlist of {n}: promoting {min(MARGIN * depth, len(keep))}")
                return index, n, depth
        return 0, 0, 0

    # the config's own warnings, once; a coarse level is a screen of the levels' making
    for msg in config_warnings(cfg):
        log(msg)
    try:
        log(f"handopt: level 0 of {n_levels - 1}: {len(keep)} designs at "
            f"{family.describe_resolution(levels[0].resolution)}")
        run(levels[0], keep)
        for lv in levels[1:]:
            settle(lv)
        # two adjacent levels may agree while the final winners still lie deep in an
        # earlier level's list: grow that level's shortlist and settle the levels after it
        while True:
            index, n, depth = shallow_level()
            if not index:
                break
            levels[index].checks.append((n, depth))
            ensure(index, min(len(keep), MARGIN * depth))
            for later in levels[index + 1:]:
                settle(later)
    except _Stop:
        return summary
    final = ranking(n_levels - 1)
    scores = _scores(levels[-1].path, [per_level[-1][i] for i in final[:top]], metric)
    summary.top = [(per_level[-1][i].design_id, per_level[-1][i].topology, float(h))
                   for i, h in zip(final[:top], scores)]
    return summary

