"""``handopt refine``: derivative-free search from a study's best designs (thin; see
:mod:`handopt.sweep.refine`)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from handopt.cli.common import EXIT_SIGINT, MAX_JOBS, MAX_ROWS, MAX_SEED, fail, load_config, read_results, usable_cores

__all__ = ["refine"]


@click.command()
@click.argument("results", type=click.Path(file_okay=False))
@click.option("--config", "config_path", required=True, type=click.Path(dir_okay=False),
              help="The config RESULTS were swept with (its sample space bounds the search).")
@click.option("-o", "--output", default=None,
              help="Results directory of every design the searches score [default: RESULTS's name + .refined].")
@click.option("--top", type=click.IntRange(min=1, max=MAX_ROWS), default=5, show_default=True,
              help="Refine the N best designs of RESULTS.")
@click.option("--budget", type=click.IntRange(min=1, max=100000), default=20, show_default=True, metavar="EVALS",
              help="Designs each search may score.")
@click.option("-j", "--jobs", type=click.IntRange(min=1, max=MAX_JOBS), default=None,
              help=f"Worker processes [default: the usable cores, {usable_cores()} here].")
@click.option("--seed", type=click.IntRange(min=0, max=MAX_SEED), default=0, show_default=True,
              help="Accepted for scripts; it changes nothing, as neither optimiser draws random numbers "
                   "(the searches are deterministic).")
@click.option("--optimizer", type=click.Choice(["nelder-mead", "powell"]), default="nelder-mead",
              show_default=True,
              help="scipy.optimize's bounded Nelder-Mead or Powell (docs/model.md §12).")
def refine(results, config_path, output, top, budget, jobs, seed, optimizer):
    """Optimise the continuous parameters of RESULTS's best designs.

    Each of the --top designs is searched within CONFIG's sample space (its topology, or
    a fractal design's depth, fixed) at CONFIG's resolution for a higher H. Every design
    scored is a row of OUTPUT (rank it with handopt rank OUTPUT); re-running resumes.
    """
    cfg = load_config(config_path)
    manifest_path = Path(results) / "_manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError) as exc:
        fail(f"{results}: not a handopt results directory (cannot read {manifest_path.name}: {exc})")
    if manifest.get("config_hash") != cfg.hash():
        fail(f"{results}: results of another config than {config_path} (config hashes differ); give the config "
             f"they were swept with")
    from handopt.families.registry import revisions

    if (manifest.get("model_revision") or {}) != revisions(cfg):
        fail(f"{results}: results of another model revision ({manifest.get('model_revision')}, this handopt "
             f"{revisions(cfg)}); re-sweep them first")
    rows = read_results(results)
    n = rows["design_id"].nunique()
    if top > n:
        fail(f"--top {top}: {results} holds only {n} designs")
    out = output or str(Path(results).with_name(Path(results).name + ".refined"))
    from handopt.sweep.refine import refine as run
    from handopt.sweep.store import StoreError

    try:
        s = run(cfg, rows, out, top=top, budget=budget, jobs=jobs or usable_cores(), seed=seed,
                optimizer=optimizer)
    except (ValueError, StoreError) as exc:
        fail(str(exc))
    for k, se in enumerate(s.searches):
        gain = se.best_score / se.start_score if se.start_score > 0 else float("nan")
        click.echo(f"{k + 1}. {se.start.topology} {se.start.design_id}: {se.start_score:.6g} -> {se.best_score:.6g} "
                   f"(x{gain:.3f}) as {se.best.design_id}, {se.evaluations} designs scored")
        spec = {"family": se.best.family, "topology": se.best.topology, **se.best.params}
        click.echo(f"   --design '{json.dumps(spec)}'")
        if se.error:
            click.echo(f"handopt: search {k + 1} stopped early: {se.error}", err=True)
    click.echo(f"{s.evaluated} designs newly scored -> {out}; next: handopt rank {out}", err=True)
    if s.interrupted:
        click.echo("handopt: interrupted; the scored designs are kept. Resume by running the same command again.",
                   err=True)
        sys.exit(EXIT_SIGINT)
    if any(se.error for se in s.searches):
        sys.exit(1)
