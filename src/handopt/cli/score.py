"""``handopt score``: one design's per-object metrics and summary (thin; see :mod:`handopt.score`)."""
from __future__ import annotations

import json

import click

from handopt.cli.common import MAX_JOBS, emit, fail, finite, json_default, load_config

__all__ = ["score"]


@click.command()
@click.option("--design", "design_text", required=True,
              help="Design JSON object (as inspect), or a design_id (hex digits) of --config.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False),
              help="Resolution, constants, seed and objects [default: the built-in defaults, T1-T10, seed 0].")
@click.option("--objects", "objects_text", metavar="IDS",
              help="Comma-separated objects (built-in ids or names, object files) instead of the config's.")
@click.option("-j", "--jobs", type=click.IntRange(min=1, max=MAX_JOBS), default=1, show_default=True,
              help="Worker processes over the objects (results do not depend on it).")
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True)
def score(design_text, config_path, objects_text, jobs, fmt):
    """Score one design on the objects: the rows a sweep would write, and its summary (H).

    The rows equal those of `handopt sweep` for the same design under the same config
    (resolution, constants, seed), whatever -j. Exit 1 when an evaluation failed.
    """
    from handopt.inspection import InspectError
    from handopt.score import design_summary, score_design

    cfg = load_config(config_path) if config_path else None
    keys = [k.strip() for k in objects_text.split(",") if k.strip()] if objects_text is not None else None
    if keys is not None and not keys:
        fail("--objects: expected at least one object id")
    try:
        rows = score_design(design_text, cfg, keys, jobs)
    except InspectError as exc:
        fail(str(exc))
    summary = design_summary(rows)
    if fmt == "json":
        out = {"summary": summary, "objects": rows.to_dict(orient="records")}
        click.echo(json.dumps(finite(out), indent=1, default=json_default))
    elif fmt == "csv":
        emit(rows, fmt)
    else:
        skip = {"design_id", "family", "topology", "error", "valid"} | {c for c in rows.columns if rows[c].isna().all()}
        emit(rows[[c for c in rows.columns if c not in skip or c == "error" and (rows[c] != "").any()]], fmt)
        from handopt.families.registry import get

        cols = [c for c in get(summary["family"]).design_columns() if c in summary and c != "H_norm"]
        click.echo(f"# {summary['topology']} {summary['design_id']} over {summary['n_objects']} objects: "
                   + ", ".join(f"{c} = {summary[c]:.6g}" for c in cols))
    if (rows["error"] != "").any():
        fail(f"{int((rows['error'] != '').sum())} evaluation(s) failed (see the error column)", 1)
