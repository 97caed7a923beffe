"""The Model W study's Fig. 4A in simulation: where objects come to rest (docs/model.md §11).

From a results dataset (a ``handopt sweep`` output, read with ``pandas.read_parquet``)
this picks the top design by H (mean ``manipulability`` over objects) and the top design
of every topology present, and recomputes each one's energy maps under the config's
current model. On every object it lets the object go from a 6 × 5 grid of start poses
over the test box (θ = 0) under every sampled command (quasi-static motion) and prints,
per design over its objects:

- runs: (start, command) pairs from feasible starts (infeasible starts are left out and
  counted apart);
- escaped %: runs that reached the border of the pose box;
- moved %: runs that left their start (a start where no finger touches the object lies
  on a flat, zero-energy part of the map and stays there, at share 0);
- below 10 %: endpoints in the lowest 10 % of their command's energy range, of the rest
  endpoints and of all runs (the study: its objects ended in the lowest 10 %);
- the same of the runs that moved, the median share, and caged %: rest endpoints that are
  caged rest states (§5, §11), i.e. grasps rather than an object lying loose.

Then the top design's numbers object by object, and the wall time. Designs are chosen by
the dataset's H, which may come from an older model revision; everything printed is
recomputed.

    python benchmarks/endpoints.py RESULTS [--config configs/modelw.yaml] [--objects T1 ... T10]
        [--per-topology | --no-per-topology]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

PARAMS = ("palm", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3")


def pick_designs(df, per_topology: bool = True):
    """The top design by H, then the top of each other topology (by H, best first):
    a list of (row of the per-design table, why)."""
    ok = df[(df["family"] == "serial") & df["valid"] & (df["error"].fillna("") == "")]
    per = ok.groupby("design_id", sort=False).agg(
        topology=("topology", "first"), H=("manipulability", "mean"), n_objects=("object", "nunique"),
        **{p: (p, "first") for p in PARAMS if p in ok.columns})
    per = per.sort_values("H", ascending=False, kind="mergesort")
    if not len(per):
        raise SystemExit("no valid serial design in the results")
    top = per.iloc[0]
    out = [(top, "top H")]
    if per_topology:
        for topo, sub in per.groupby("topology", sort=False):
            best = sub.iloc[0]
            if best.name != top.name:
                out.append((best, f"top {topo}"))
    return out


def design_json(row) -> str:
    k = len(row["topology"])
    return json.dumps({"topology": row["topology"], "palm": float(row["palm"]),
                       "d": [float(row[f"d_{j + 1}"]) for j in range(k)],
                       "phi": [float(row[f"phi_{j + 1}"]) for j in range(k)]})


def run_design(design, st, objects) -> dict:
    """Endpoint experiment of one design on each object: {object: summary arrays}."""
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.endpoints import REST, endpoint_experiment, start_grid
    from handopt.families.serial.manipulation import state_index
    from handopt.families.serial.maps import design_maps
    from handopt.inspection import load_shape

    sd = design_from_params(design.topology, design.params)
    out = {}
    for obj in objects:
        shape = load_shape(obj)
        maps = design_maps(sd, shape, st.resolution, st.constants, st.seed, design.design_id, st.constants.eps_move)
        if maps is None:
            out[obj] = None
            continue
        ep = endpoint_experiment(maps, start_grid(maps.grid))
        rest = ep.outcome == REST
        caged = state_index(maps.graph(), np.broadcast_to(ep.rows, ep.rest.shape), ep.rest) >= 0
        out[obj] = {"outcome": ep.outcome, "share": ep.share, "moved": ep.moved, "caged": caged & rest}
    return out


def summary(parts) -> dict:
    """Pooled numbers of the experiments ``parts`` (dicts of run_design)."""
    from handopt.families.serial.endpoints import ESCAPE, INFEASIBLE, REST

    parts = [p for p in parts if p is not None]
    if not parts:
        return {"runs": 0}
    cat = {k: np.concatenate([p[k].ravel() for p in parts]) for k in parts[0]}
    feas = cat["outcome"] != INFEASIBLE
    rest = cat["outcome"] == REST
    runs = int(feas.sum())
    share = cat["share"][rest]
    moved_rest = cat["moved"][rest]
    low = share < 10.0

    def pct(a, b):
        return 100.0 * a / b if b else float("nan")

    return {"runs": runs, "infeasible": int((~feas).sum()),
            "escaped": pct(int((cat["outcome"] == ESCAPE).sum()), runs),
            "moved": pct(int(cat["moved"][feas].sum()), runs),
            "low_rest": pct(int(low.sum()), len(share)), "low_all": pct(int(low.sum()), runs),
            "low_moved": pct(int((low & moved_rest).sum()), int(moved_rest.sum())),
            "median": float(np.median(share)) if len(share) else float("nan"),
            "median_moved": float(np.median(share[moved_rest])) if moved_rest.any() else float("nan"),
            "caged": pct(int(cat["caged"].sum()), len(share))}


HEAD = ("design", "topology", "why", "H (data)", "objects", "runs", "infeas.", "escaped", "moved",
        "<10% rest", "<10% all", "<10% moved", "median", "med. moved", "caged")
FMT = "{:<16} {:<8} {:<9} {:>8} {:>7} {:>6} {:>7} {:>7} {:>6} {:>9} {:>8} {:>10} {:>6} {:>10} {:>6}"


def _row(name, topo, why, H, objects, s):
    if not s.get("runs"):
        return FMT.format(name, topo, why, H, objects, 0, s.get("infeasible", "-"), *["-"] * 8)

    def p(v):
        return "-" if not np.isfinite(v) else f"{v:.1f}%"

    return FMT.format(name, topo, why, H, objects, s["runs"], s["infeasible"], p(s["escaped"]), p(s["moved"]),
                      p(s["low_rest"]), p(s["low_all"]), p(s["low_moved"]), p(s["median"]), p(s["median_moved"]),
                      p(s["caged"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", help="handopt sweep output (a parquet file or directory)")
    ap.add_argument("--config", default="configs/modelw.yaml", help="its config (default configs/modelw.yaml)")
    ap.add_argument("--objects", nargs="+", help="objects to run on (default: the config's)")
    ap.add_argument("--per-topology", action=argparse.BooleanOptionalAction, default=True,
                    help="also the top design of each topology (default: yes)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import pandas as pd

    from handopt.config import load_config
    from handopt.families.registry import get
    from handopt.inspection import parse_design

    cfg = load_config(args.config)
    st = get("serial").settings(cfg)
    objects = args.objects or [o.path or o.key for o in cfg.objects]
    df = pd.read_parquet(args.results)
    picks = pick_designs(df, args.per_topology)
    print(f"results: {args.results} ({df['design_id'].nunique()} designs); config: {args.config}")
    print(f"objects: {' '.join(objects)}; starts: 6 x 5 over the test box at θ = 0; commands: the "
          f"{cfg.resolution.commands} + 2 sampled of each design; shares in % of each command's energy range\n")
    print(FMT.format(*HEAD))
    top_parts = None
    for row, why in picks:
        design = parse_design(design_json(row), cfg)
        parts = run_design(design, st, objects)
        if top_parts is None:
            top_parts = (design, row, parts)
        print(_row(design.design_id, row["topology"], why, f"{row['H']:.4f}", len(objects),
                   summary(parts.values())), flush=True)
    design, row, parts = top_parts
    print(f"\ntop design {design.design_id} ({row['topology']}) by object:")
    print(FMT.format(*HEAD))
    for obj, part in parts.items():
        print(_row(design.design_id, row["topology"], obj, "", 1, summary([part])))
    print(f"\nwall time: {time.perf_counter() - t0:.1f} s (imports, numba cache loads and every map included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
