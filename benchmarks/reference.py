"""Reference results of a whole study, kept in the repository, and checks against them.

``write`` turns a finished sweep of a config into ``benchmarks/data/<name>.csv`` (one row
per design: design_id, topology, the parameters, H and H_norm, best first; floats in
the shortest form that reads back exactly) and ``<name>.json`` beside it (the config and its hash, handopt's
version, the model revision, the seed, the objects, the commit and date given). The
study is long (hours on 2 cores), so the table lets a claim about it be checked without
running it again:

``check`` compares any results of the same config (a ``--sample`` sweep, a
``--designs`` shortlist, an ``optimize`` output) with the table: every design of
RESULTS must be in it with the same H to 1e-9 relative (the identity rule of
docs/model.md), and with ``--top K`` it reports how many of the table's top K are in
the top K of RESULTS (the recall of a multi-fidelity study). Exit 1 when a design
disagrees, or when a revision or the config hash differs (a model change: write the table
again).

    python benchmarks/reference.py write RESULTS --name modelw-r3 --commit SHA [--date D]
    python benchmarks/reference.py check RESULTS [--reference benchmarks/data/modelw-r3.csv] [--top 10] [--new-ok]

With ``--new-ok`` designs absent from the table (a ``refine`` output's, off the config's
grid) are not an error: the best of them is compared with the table's best.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
REL_TOL = 1e-9
KEYS = ["design_id", "topology", "palm", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3"]


def _manifest(results: Path) -> dict:
    path = Path(results) / "_manifest.json"
    if not path.is_file():
        sys.exit(f"{results}: not a results dataset (no _manifest.json)")
    return json.loads(path.read_text())


def _designs(results: Path) -> pd.DataFrame:
    from handopt.rank import aggregate_designs

    agg = aggregate_designs(pd.read_parquet(results))
    return agg.sort_values(["H", "design_id"], ascending=[False, True]).reset_index(drop=True)


def write(results: Path, name: str, commit: str, date: str | None) -> None:
    man = _manifest(results)
    d = _designs(results)
    expected = man.get("designs_total")
    if expected is not None and len(d) != expected:
        sys.exit(f"{results}: {len(d)} designs, the config has {expected}: finish the sweep first")
    missing = [c for c in KEYS if c not in d.columns]
    if missing:
        sys.exit(f"{results}: no column {', '.join(missing)} (a serial study is expected)")
    DATA.mkdir(exist_ok=True)
    table = d[KEYS + ["H", "H_norm"]]
    csv = DATA / f"{name}.csv"
    table.to_csv(csv, index=False)  # floats as repr: the shortest text that reads back exactly
    import handopt

    meta = {
        "name": name,
        "config_hash": man["config_hash"],
        "seed": man.get("seed"),
        "handopt_version": man.get("handopt_version", handopt.__version__),
        "model_revision": man.get("model_revision"),
        "commit": commit,
        "date": date or dt.date.today().isoformat(),
        "designs": len(table),
        "objects": man.get("objects"),
        "columns": {"H": "mean manipulability over the objects (N)",
                    "H_norm": "mean over objects of manipulability / the best design's on that object"},
    }
    (DATA / f"{name}.json").write_text(json.dumps(meta, indent=1) + "\n")
    print(f"wrote {csv} ({len(table)} designs) and {name}.json")


def compare(designs: pd.DataFrame, ref: pd.DataFrame, top: int | None) -> dict:
    """Agreement of per-design results with the reference table (both sorted best first)."""
    m = designs[["design_id", "H"]].merge(ref[["design_id", "H"]], on="design_id", how="left",
                                           suffixes=("", "_ref"), indicator=True)
    absent = m.loc[m["_merge"] == "left_only", "design_id"].tolist()
    both = m[m["_merge"] == "both"]
    scale = np.maximum(np.abs(both["H_ref"].to_numpy()), 1e-300)
    rel = np.abs(both["H"].to_numpy() - both["H_ref"].to_numpy()) / scale
    rel[(both["H"].to_numpy() == 0) & (both["H_ref"].to_numpy() == 0)] = 0.0
    out = {"designs": len(designs), "absent": absent, "compared": len(both),
           "max_rel": float(rel.max()) if len(rel) else 0.0,
           "disagree": both.loc[rel > REL_TOL, "design_id"].tolist()}
    if top:
        ref_top = ref["design_id"].head(top).tolist()
        got_top = designs["design_id"].head(top).tolist()
        out["recall"] = len(set(ref_top) & set(got_top))
        out["same_order"] = ref_top == got_top
        ranks = {d: i + 1 for i, d in enumerate(ref["design_id"])}
        out["ranks_of_top"] = [ranks.get(d) for d in got_top]
    return out


def check(results: Path, reference: Path, top: int | None, new_ok: bool = False) -> int:
    ref = pd.read_csv(reference, dtype={"design_id": str})
    meta = json.loads(reference.with_suffix(".json").read_text())
    man = _manifest(results)
    status = 0
    if man["config_hash"] != meta["config_hash"]:
        print(f"config hash {man['config_hash'][:12]} is not the reference's {meta['config_hash'][:12]}: "
              "results of another config (or resolution)")
        status = 1
    revs = man.get("model_revision")
    if revs != meta["model_revision"]:
        print(f"model revisions {revs} are not the reference's {meta['model_revision']}: write the table again")
        status = 1
    designs = _designs(results)
    got = compare(designs, ref, top)
    print(f"{got['designs']} designs of {results}; {got['compared']} in the reference "
          f"({meta['name']}, commit {meta['commit'][:10]}, {meta['date']}); "
          f"largest relative |dH| {got['max_rel']:.3g}")
    if got["absent"] and new_ok:
        new = designs[designs["design_id"].isin(got["absent"])].iloc[0]
        print(f"not in the reference (off its grid): {len(got['absent'])}; the best of them, {new['topology']} "
              f"{new['design_id']}, H {new['H']:.6g}, is {new['H'] / ref['H'].iloc[0]:.4g}x the reference's best "
              f"({ref['topology'].iloc[0]} {ref['design_id'].iloc[0]}, H {ref['H'].iloc[0]:.6g})")
    elif got["absent"]:
        print(f"not in the reference: {len(got['absent'])} (e.g. {', '.join(got['absent'][:3])}; "
              "--new-ok for designs off its grid, as refine's)")
        status = 1
    if got["disagree"]:
        print(f"H differs by more than {REL_TOL:g} relative: {len(got['disagree'])} designs "
              f"(e.g. {', '.join(got['disagree'][:3])})")
        status = 1
    if top:
        print(f"top {top}: {got['recall']}/{top} of the reference's top {top}"
              f"{' in the same order' if got['same_order'] else ''}; their reference ranks {got['ranks_of_top']}")
    return status


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="a finished sweep -> benchmarks/data/NAME.csv and NAME.json")
    w.add_argument("results", type=Path)
    w.add_argument("--name", required=True)
    w.add_argument("--commit", required=True, help="the commit the sweep ran (git rev-parse HEAD there)")
    w.add_argument("--date", help="when the sweep ran [default: today]")
    c = sub.add_parser("check", help="results of the same config against a reference table")
    c.add_argument("results", type=Path)
    c.add_argument("--reference", type=Path, default=DATA / "modelw-r3.csv")
    c.add_argument("--top", type=int, default=10, help="recall of the reference's top K [default: 10; 0: none]")
    c.add_argument("--new-ok", action="store_true",
                   help="designs absent from the table (refine's, off its grid) are reported, not an error")
    a = ap.parse_args(argv)
    if a.cmd == "write":
        write(a.results, a.name, a.commit, a.date)
        return 0
    return check(a.results, a.reference, a.top or None, a.new_ok)


if __name__ == "__main__":
    sys.exit(main())
