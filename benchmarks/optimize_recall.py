"""Top-K recall of ``handopt optimize`` against exhaustive sweeps of the same configs.

For each config (default: those in benchmarks/configs/, of other shapes than the Model W
study: two-joint fingers only, one object only, other actuator constants, a fractal
sample) runs the full sweep and the multi-fidelity study, and prints per config: designs,
the top-K recall (how many of the study's top K are in the exhaustive run's top K, a tie
with the K-th best counting as in), whether the study's last-level rows equal the
exhaustive rows for the same designs, the shortlist rounds of each level (size, and the
rank the winners reached), and both wall times.

    python benchmarks/optimize_recall.py [-j 2] [--top 10] [--levels 3] [CONFIG ...]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent


def _scores(path):
    """Each design's score by its family's default metric (H, stable_fraction), best first."""
    from handopt.families.registry import get
    from handopt.rank import aggregate_designs

    agg = aggregate_designs(pd.read_parquet(path))
    metric = get(agg["family"].iloc[0]).default_metric
    return agg.set_index("design_id")[metric].sort_values(ascending=False, kind="stable")


def check(config: Path, jobs: int, top: int, n_levels: int, tmp: Path) -> dict:
    from handopt.config import load_config
    from handopt.sweep.optimize import optimize
    from handopt.sweep.runner import run_sweep

    cfg = load_config(config)
    quiet = lambda msg: None  # noqa: E731
    t0 = time.perf_counter()
    run_sweep(cfg, tmp / "full.parquet", jobs=jobs, progress=False, log=quiet)
    t_full = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = optimize(cfg, tmp / "opt.parquet", jobs=jobs, top=top, n_levels=n_levels, progress=False, log=quiet)
    t_opt = time.perf_counter() - t0
    full, opt = pd.read_parquet(tmp / "full.parquet"), pd.read_parquet(tmp / "opt.parquet")
    # recall counts a design whose exhaustive score ties the K-th best's as found: a score
    # shared by several designs (common for stable_fraction) has no one right order
    scores, got = _scores(tmp / "full.parquet"), [d for d, _, _ in s.top]
    found = int(sum(scores[d] >= scores.iloc[top - 1] for d in got))
    cols = [c for c in opt.columns if c != "eval_seconds"]
    m = opt[cols].merge(full[cols], on=["design_id", "object"], suffixes=("", "_full"))
    same = len(m) == len(opt) and all(np.array_equal(m[c].to_numpy(), m[c + "_full"].to_numpy(),
                                                     equal_nan=m[c].dtype.kind == "f")
                                      for c in cols if c not in ("design_id", "object")
                                      and m[c].dtype.kind in "fb")
    return {"config": config.stem, "designs": full["design_id"].nunique(), "recall": found,
            "rows_equal": same, "rounds": "; ".join(f"L{lv.index}: " + (", ".join(f"{n}→{d}" for n, d in lv.rounds)
                                                                          or f"all {lv.evaluated}")
                                                     + "".join(f", grown for the final winners {n}→{d}"
                                                               for n, d in lv.checks)
                                                     for lv in s.levels),
            "exhaustive_s": t_full, "optimize_s": t_opt}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("configs", nargs="*", type=Path, default=sorted((HERE / "configs").glob("opt-*.yaml")))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--levels", type=int, default=3)
    a = ap.parse_args(argv)
    rows = []
    for c in a.configs:
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(check(c, a.jobs, a.top, a.levels, Path(tmp)))
            r = rows[-1]
            print(f"{r['config']}: {r['designs']} designs, top-{a.top} recall {r['recall']}/{a.top}, "
                  f"last-level rows equal the exhaustive ones: {r['rows_equal']}, shortlists {r['rounds']} "
                  f"(size→rank reached), exhaustive {r['exhaustive_s']:.0f} s, optimize {r['optimize_s']:.0f} s",
                  flush=True)
    print(pd.DataFrame(rows).to_string(index=False))
    return 0 if all(r["recall"] >= 0.9 * a.top and r["rows_equal"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
