"""Resolution convergence of H on a fixed sample (docs/model.md §9; core-model acceptance 5).

Evaluates a seeded sample of Model W designs on three objects at the default resolution
and at the finer one of docs/model.md §9 (1.5× joint samples, pose steps ÷ 1.5, 2× commands),
and prints H per design, the relative change of the sample's mean H (and of its two
parts: the mean radius over every feasible test pose, ``manipulability_free``, and the
share of cageable test poses), the median per-design change, the Spearman ρ of the two
rankings, how many of one ranking's top designs the other
keeps near its top, and the mean time per (design, object) at both resolutions.

``--against`` swaps the finer resolution for any other, to ask whether a coarser one ranks
designs as the default does (the question behind a coarse-to-fine sweep):

    python benchmarks/convergence.py [--designs 30] [--objects T1 T3 T8] [-j 2]
    python benchmarks/convergence.py --against joint_samples=8,angle_step=20,commands=128
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _pair(design, key, res, settings):
    from handopt.objects import builtin
    from handopt.sweep.tasks import evaluate_task

    st = {**settings, "serial": dataclasses.replace(settings["serial"], resolution=res)}
    t0 = time.perf_counter()
    row = evaluate_task([design], [(key, builtin(key))], st)[0]
    return (design.design_id, key, row["manipulability"], time.perf_counter() - t0, row["manipulability_free"],
            row["cageable_fraction"])


#: --against keys and the unit their numbers are given in
_AGAINST = {"joint_samples": (int, 1), "commands": (int, 1), "boundary_iterations": (int, 1),
            "pose_step": (float, 1e-3), "angle_step": (float, math.pi / 180)}


def resolution_against(text, base):
    """The resolution named by --against: 'finer', or key=value pairs (pose_step in mm,
    angle_step in degrees) applied to the default."""
    if text == "finer":
        return base.model_copy(update=dict(joint_samples=int(round(base.joint_samples * 1.5)),
                                           pose_step=base.pose_step / 1.5, angle_step=base.angle_step / 1.5,
                                           commands=base.commands * 2))
    changes = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in _AGAINST:
            raise SystemExit(f"convergence.py: error: --against {text!r}: expected 'finer' or key=value pairs "
                             f"with keys {', '.join(_AGAINST)}")
        kind, unit = _AGAINST[key]
        try:
            changes[key] = kind(value) * unit if kind is float else kind(value)
        except ValueError:
            raise SystemExit(f"convergence.py: error: --against {key}={value!r}: expected a number") from None
    return base.model_copy(update=changes)


def _kept(a, b, frac):
    """Share of the top ``frac`` designs by ``a`` that are in the top 2·frac by ``b``."""
    n = len(a)
    top = max(1, int(round(frac * n)))
    wide = min(n, 2 * top)
    ta = set(np.argsort(-a, kind="stable")[:top])
    tb = set(np.argsort(-b, kind="stable")[:wide])
    return len(ta & tb) / top, top, wide


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=30)
    ap.add_argument("--objects", nargs="+", default=["T1", "T3", "T8"])
    ap.add_argument("--seed", type=int, default=0, help="seed of the design sample")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--against", default="finer",
                    help="'finer' (docs/model.md §9) or key=value pairs, e.g. joint_samples=8,angle_step=20 "
                         "(pose_step in mm, angle_step in deg)")
    ap.add_argument("--cache", metavar="DIR",
                    help="keep each resolution's per-pair results here and reuse them for the same "
                         "resolution, sample and objects (clear it after changing the model code)")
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
    base = st["serial"].resolution
    other = resolution_against(args.against, base)
    print(f"# {len(pick)} designs x {len(args.objects)} objects, {args.jobs} workers, {os.cpu_count()} cores")
    print(f"# default: {base!r}\n# other:   {other!r}")
    out = {}
    for name, res in (("default", base), ("other", other)):
        ckey = hashlib.sha256(repr((res, [d.design_id for d in pick], args.objects)).encode()).hexdigest()[:16]
        cached = Path(args.cache) / f"{ckey}.json" if args.cache else None
        if cached is not None and cached.exists():
            saved = json.loads(cached.read_text())
            rows, wall = [tuple(r) for r in saved["rows"]], saved["wall"]
            print(f"# {name}: results from {cached}")
        else:
            t0 = time.perf_counter()
            rows = Parallel(n_jobs=args.jobs)(delayed(_pair)(d, k, res, st) for d in pick for k in args.objects)
            wall = time.perf_counter() - t0
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                cached.write_text(json.dumps({"resolution": repr(res), "rows": rows, "wall": wall}))
        H, parts = {}, {}
        for did, key, m, _, *more in rows:  # caches written before the two parts have none
            H.setdefault(did, []).append(m)
            parts.setdefault(did, []).append(more or [math.nan, math.nan])
        out[name] = ({k: float(np.mean(v)) for k, v in H.items()}, [r[3] for r in rows], wall,
                     {k: np.mean(v, axis=0) for k, v in parts.items()})
        print(f"{name:8s}: wall {wall:8.1f} s, mean {np.mean(out[name][1]):.3f} s per (design, object)")
        sys.stdout.flush()
    Hd, Hf = out["default"][0], out["other"][0]
    ids = [d.design_id for d in pick]
    a = np.array([Hd[i] for i in ids])
    b = np.array([Hf[i] for i in ids])
    print(f"{'design_id':16s} {'topology':8s} {'H_default':>10s} {'H_other':>10s}")
    for d, x, y in zip(pick, a, b):
        print(f"{d.design_id:16s} {d.topology:8s} {x:10.5f} {y:10.5f}")
    rel_mean = abs(b.mean() - a.mean()) / a.mean() if a.mean() > 0 else math.nan
    nz = a > 0
    rel_med = float(np.median(np.abs(b[nz] - a[nz]) / a[nz])) if nz.any() else math.nan
    rho = spearmanr(a, b).statistic
    # designs at H = 0 tie at the bottom of both rankings and flatter rho; the nonzero ones say more
    rho_nz = spearmanr(a[nz], b[nz]).statistic if nz.sum() > 2 else math.nan
    print(f"mean H: default {a.mean():.5f}, other {b.mean():.5f}, relative change {rel_mean:.2%} "
          f"(target for 'finer' < 5 %)")
    print(f"median per-design relative change {rel_med:.2%}; Spearman rho {rho:.3f} (target for 'finer' >= 0.95); "
          f"over the {int(nz.sum())} designs with H > 0 at the default: {rho_nz:.3f}")
    # where H moved: the radii (manipulability_free, every feasible test pose) or which
    # poses count (cageable_fraction)
    for j, what in enumerate(("manipulability_free", "cageable_fraction")):
        pa = np.array([out["default"][3][i][j] for i in ids])
        pb = np.array([out["other"][3][i][j] for i in ids])
        if np.isfinite(pa).all() and np.isfinite(pb).all() and pa.mean() > 0:
            print(f"mean {what} over the designs: default {pa.mean():.5f}, other {pb.mean():.5f}, "
                  f"relative change {(pb.mean() - pa.mean()) / pa.mean():+.2%}")
    for frac in (0.1, 0.2):
        kept, top, wide = _kept(a, b, frac)
        print(f"of the default's top {top} designs, {kept:.0%} are in the other's top {wide}")
    td, to = np.mean(out["default"][1]), np.mean(out["other"][1])
    print(f"mean time per (design, object): default {td:.3f} s, other {to:.3f} s ({td / to:.2f}x; "
          f"one worker's view, {args.jobs} workers in parallel)")


if __name__ == "__main__":
    main()
