"""Resolution convergence of H on a fixed sample (DESIGN.md §9; core-model acceptance 5).

Evaluates a seeded sample of Model W designs on three objects at the default resolution
and at the finer one of DESIGN.md §9 (1.5× joint samples, pose steps ÷ 1.5, 2× commands),
and prints H per design, the relative change of the sample's mean H, the median per-design
change, the Spearman ρ of the two rankings and the mean time per (design, object) at the
default resolution.

    python benchmarks/convergence.py [--designs 30] [--objects T1 T3 T8] [-j 2]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _pair(design, key, res, settings):
    from handopt.objects import builtin
    from handopt.sweep.tasks import evaluate_rows

    st = dataclasses.replace(settings, resolution=res)
    t0 = time.perf_counter()
    row = evaluate_rows(design, [(key, builtin(key))], st)[0]
    return design.design_id, key, row["manipulability"], time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=30)
    ap.add_argument("--objects", nargs="+", default=["T1", "T3", "T8"])
    ap.add_argument("--seed", type=int, default=0, help="seed of the design sample")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args(argv)

    from joblib import Parallel, delayed
    from scipy.stats import spearmanr

    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import settings_from_config

    cfg = load_config(ROOT / "configs" / "modelw.yaml")
    designs = sample_designs(cfg)
    rng = np.random.default_rng(args.seed)
    pick = [designs[i] for i in sorted(rng.choice(len(designs), args.designs, replace=False))]
    st = settings_from_config(cfg)
    base = st.resolution
    fine = dataclasses.replace(base, joint_samples=int(round(base.joint_samples * 1.5)),
                               pose_step=base.pose_step / 1.5, angle_step=base.angle_step / 1.5,
                               commands=base.commands * 2)
    print(f"# {len(pick)} designs x {len(args.objects)} objects, {args.jobs} workers, {os.cpu_count()} cores")
    print(f"# default: {base}\n# finer:   {fine}")
    out = {}
    for name, res in (("default", base), ("finer", fine)):
        t0 = time.perf_counter()
        rows = Parallel(n_jobs=args.jobs)(delayed(_pair)(d, k, res, st) for d in pick for k in args.objects)
        wall = time.perf_counter() - t0
        H = {}
        for did, key, m, _ in rows:
            H.setdefault(did, []).append(m)
        out[name] = ({k: float(np.mean(v)) for k, v in H.items()}, [r[3] for r in rows], wall)
        print(f"{name:8s}: wall {wall:8.1f} s, mean {np.mean(out[name][1]):.3f} s per (design, object)")
        sys.stdout.flush()
    Hd, Hf = out["default"][0], out["finer"][0]
    ids = [d.design_id for d in pick]
    a = np.array([Hd[i] for i in ids])
    b = np.array([Hf[i] for i in ids])
    print(f"{'design_id':16s} {'topology':8s} {'H_default':>10s} {'H_finer':>10s}")
    for d, x, y in zip(pick, a, b):
        print(f"{d.design_id:16s} {d.topology:8s} {x:10.5f} {y:10.5f}")
    rel_mean = abs(b.mean() - a.mean()) / a.mean() if a.mean() > 0 else math.nan
    nz = a > 0
    rel_med = float(np.median(np.abs(b[nz] - a[nz]) / a[nz])) if nz.any() else math.nan
    rho = spearmanr(a, b).statistic
    print(f"mean H: default {a.mean():.5f}, finer {b.mean():.5f}, relative change {rel_mean:.2%} (target < 5 %)")
    print(f"median per-design relative change {rel_med:.2%}; Spearman rho {rho:.3f} (target >= 0.95)")
    print(f"mean time per (design, object) at the default resolution: {np.mean(out['default'][1]):.3f} s "
          f"(one worker's view, {args.jobs} workers in parallel)")


if __name__ == "__main__":
    main()
