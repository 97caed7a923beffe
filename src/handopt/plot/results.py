"""Figures of a results dataset: the ranking by topology and a Pareto front."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from handopt.plot.figure import JOINT_COLOURS, PlotError, new_figure

__all__ = ["ranking_figure", "pareto_figure"]


def _joints(topology) -> int:
    return len(str(topology))


def _box(ax, x, vals, colour, w=0.3):
    """Tukey box (quartiles, whiskers to the furthest value within 1.5 IQR).

    Drawn by hand: ``Axes.boxplot`` reads every rcParam, which imports pyplot and
    resolves the global backend.
    """
    if not len(vals):
        return
    q1, med, q3 = np.percentile(vals, [25, 50, 75])
    lo = vals[vals >= q1 - 1.5 * (q3 - q1)].min()
    hi = vals[vals <= q3 + 1.5 * (q3 - q1)].max()
    ax.add_patch(Polygon([(x - w, q1), (x + w, q1), (x + w, q3), (x - w, q3)], fc=colour, alpha=0.35,
                         ec=colour, zorder=1))
    ax.plot([x - w, x + w], [med, med], color="k", lw=1.2, zorder=2)
    ax.plot([x, x], [lo, q1], [x, x], [q3, hi], color=colour, lw=1, zorder=1)
    ax.plot([x - w / 2, x + w / 2, np.nan, x - w / 2, x + w / 2], [lo, lo, np.nan, hi, hi], color=colour,
            lw=1, zorder=1)


def check_metric(designs, m: str, what: str = "metric") -> None:
    """PlotError unless ``m`` is a numeric column of the aggregated designs (not an id or
    a name: ``topology`` would fail inside matplotlib)."""
    if m not in designs.columns or designs[m].dtype.kind not in "fiu":
        have = [c for c in designs.columns if designs[c].dtype.kind == "f"]
        raise PlotError(f"unknown {what} {m!r} (have: {', '.join(have)})")


def ranking_figure(designs, metric: str | None = None, top: int = 5, size=None) -> Figure:
    """Serial: ``metric`` (default H) by topology, box + strip, top designs starred.
    Fractal: the stability metrics by depth n. Both panels when both families are present."""
    from handopt.families.registry import FAMILIES

    fams = [f for f in FAMILIES.values() if (designs["family"] == f.name).any()]
    if not fams:
        raise PlotError("no designs in these results")
    if metric is not None:
        check_metric(designs, metric)
        own = [f for f in fams if metric in f.design_columns()]
        fams = own or fams  # a metric of some families only: no empty panels for the others
    fig = new_figure(size)
    subs = fig.subfigures(len(fams), 1) if len(fams) > 1 else [fig]
    rng = np.random.default_rng(0)  # fixed jitter: the same results give the same picture
    for sf, fam in zip(subs, fams):
        d = designs[designs["family"] == fam.name]
        if fam.topology_order:
            m = metric if metric and metric in d.columns else fam.default_metric
            topos = [t for t in fam.topology_order if (d["topology"] == t).any()]
            ax = sf.add_subplot()
            data = [d.loc[d["topology"] == t, m].dropna().to_numpy(float) for t in topos]
            for x, (vals, t) in enumerate(zip(data, topos)):
                _box(ax, x, vals, JOINT_COLOURS[_joints(t)])
            for x, (vals, t) in enumerate(zip(data, topos)):
                ax.scatter(x + rng.uniform(-0.18, 0.18, len(vals)), vals, s=12, color=JOINT_COLOURS[_joints(t)],
                           alpha=0.8, zorder=3)
            best = d.dropna(subset=[m]).sort_values([m, "design_id"], ascending=[False, True]).head(top)
            pos = {t: i for i, t in enumerate(topos)}
            ax.scatter([pos[t] for t in best["topology"]], best[m], s=140, marker="*", fc="gold", ec="k",
                       zorder=4, label=f"top {len(best)}")
            for k, (_, row) in enumerate(best.iterrows(), 1):
                ax.annotate(f"{k}. {row['design_id'][:8]}", (pos[row["topology"]], row[m]), xytext=(8, 2 - 9 * (k % 3)),
                            textcoords="offset points", fontsize=6)
            ax.set_xticks(range(len(topos)), topos)
            ax.set_ylabel(m)
            ax.set_xlabel("topology")
            handles = [Patch(color=c, alpha=0.6, label=f"{k} joint{'s' if k > 1 else ''}")
                       for k, c in JOINT_COLOURS.items()]
            ax.legend(handles=handles + [Line2D([], [], marker="*", ls="", mfc="gold", mec="k", ms=11,
                                                label=f"top {len(best)}")], fontsize=7, loc="upper right")
            ax.set_title(f"{fam.name} designs: {m} by topology ({len(d)} designs)", fontsize=9)
            ax.grid(True, axis="y", lw=0.3)
        else:
            ms = [metric] if metric in fam.design_columns() else list(fam.summary_metrics)
            axes = sf.subplots(1, len(ms), squeeze=False)[0]
            level = fam.level_column or "topology"
            n = d[level].astype(int) if fam.level_column else d[level]
            for ax, m in zip(axes, ms):
                ns = sorted(n.unique())
                ax.scatter(n + rng.uniform(-0.12, 0.12, len(n)), d[m], s=16, color="#7570b3", alpha=0.8)
                ax.plot(ns, [d.loc[n == k, m].mean() for k in ns], "-o", color="k", ms=4, lw=1, label="mean")
                ax.set_xticks(ns)
                ax.set_xlabel(f"level {level}")
                ax.set_ylabel(m)
                ax.grid(True, lw=0.3)
            axes[0].legend(fontsize=7)
            sf.suptitle(f"{fam.name} designs by {level} ({len(d)} designs)", fontsize=9)
    return fig


def pareto_figure(designs, x: str, y: str, size=None) -> tuple[Figure, object]:
    """Per-design ``x`` against ``y`` with the Pareto front (both maximised) marked."""
    from handopt.rank import pareto_front

    for m in (x, y):
        check_metric(designs, m)
    d = designs.dropna(subset=[x, y]).reset_index(drop=True)
    if d.empty:
        raise PlotError(f"no design has both {x} and {y}")
    front = pareto_front(d, [x, y])
    fig = new_figure(size)
    ax = fig.add_subplot()
    from handopt.families.registry import FAMILIES

    # designs of families with joint topologies coloured by joint count, the others by family
    serial = d["family"].map(lambda f: f in FAMILIES and bool(FAMILIES[f].topology_order))
    for k, c in JOINT_COLOURS.items():
        sel = serial & (d["topology"].str.len() == k)
        if sel.any():
            ax.scatter(d.loc[sel, x], d.loc[sel, y], s=18, color=c, alpha=0.75,
                       label=f"{k} joint{'s' if k > 1 else ''}")
    for fam in sorted(d.loc[~serial, "family"].unique()):
        sel = d["family"] == fam
        ax.scatter(d.loc[sel, x], d.loc[sel, y], s=18, color="#666666", marker="^", label=fam)
    f = d[front].sort_values([x, y], ascending=[True, False])
    # the staircase joins front designs: everything below-left of it is dominated
    sx = np.repeat(f[x].to_numpy(float), 2)[:-1]
    sy = np.repeat(f[y].to_numpy(float), 2)[1:]
    ax.plot(sx, sy, color="#e31a1c", lw=1, zorder=2)
    ax.scatter(f[x], f[y], s=80, fc="none", ec="#e31a1c", lw=1.5, zorder=3, label=f"Pareto front ({len(f)})")
    for _, row in f.iterrows():
        ax.annotate(f"{row['topology']} {row['design_id'][:8]}", (row[x], row[y]), xytext=(5, 4),
                    textcoords="offset points", fontsize=6)
    ax.set_xlabel(f"{x} (mean over objects)")
    ax.set_ylabel(f"{y} (mean over objects)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{len(d)} designs: {y} against {x}, both maximised", fontsize=9)
    return fig, f
