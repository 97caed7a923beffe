"""``handopt optimize``: the multi-fidelity study (thin; see :mod:`handopt.sweep.optimize`)."""
from __future__ import annotations

import sys

import click

from handopt.cli.common import EXIT_SIGINT, EXIT_SIGTERM, MAX_JOBS, MAX_ROWS, fail, load_config, usable_cores

__all__ = ["optimize"]


@click.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default="optimize.parquet", show_default=True,
              help="Results directory of the last level (the config's resolution); the coarser levels are "
                   "written beside it as <name>.level0<suffix>, <name>.level1<suffix>, ...")
@click.option("-j", "--jobs", type=click.IntRange(min=1, max=MAX_JOBS), default=None,
              help=f"Worker processes [default: the usable cores, {usable_cores()} here].")
@click.option("--top", "top", type=click.IntRange(min=1, max=MAX_ROWS), default=10, show_default=True,
              help="How many winners the study must find: shortlists grow until the finer level's top K "
                   "sit in the top half of the coarser level's list.")
@click.option("--levels", "n_levels", type=click.IntRange(min=2, max=5), default=3, show_default=True,
              help="Resolution levels, the last the config's own (each coarser one coarsens it by a factor "
                   "of up to 2; docs/model.md §12).")
@click.option("--sample", type=click.IntRange(min=1, max=MAX_ROWS), metavar="N",
              help="Only about N of the config's designs (whole finger groups of every topology, as sweep "
                   "--sample).")
@click.option("--overwrite", is_flag=True, help="Replace results of a different config in the outputs.")
@click.option("--progress/--no-progress", default=None, help="As sweep's.")
def optimize(config, output, jobs, top, n_levels, sample, overwrite, progress):
    """Find CONFIG's best designs by successive halving over resolutions.

    Every design is scored at the coarsest level, then the best of each level at the next
    finer one, the last being CONFIG's own resolution: its rows are the rows a full sweep
    writes for those designs, and `handopt rank OUTPUT` ranks them. Re-running resumes
    every level. A config of one family (its default metric ranks: H for serial).
    """
    cfg = load_config(config)
    from handopt.sweep.backends import BackendError
    from handopt.sweep.memory import MemoryLimitError
    from handopt.sweep.optimize import optimize as run
    from handopt.sweep.runner import SweepError
    from handopt.sweep.store import StoreError

    if top > 0 and not str(output).strip():
        fail("-o/--output: expected the path of a results directory, got an empty one")
    select = None
    if sample is not None:
        from handopt.sweep.sampling import stratified_sample

        def select(ds):
            return stratified_sample(ds, sample, cfg.seed)
    from handopt.sweep.sampling import sample_designs

    n_designs = len(select(sample_designs(cfg)) if select else sample_designs(cfg))
    if top > n_designs:
        fail(f"--top {top}: the config has only {n_designs} designs{' in the sample' if sample else ''}")
    try:
        s = run(cfg, output, jobs=jobs or usable_cores(), top=top, n_levels=n_levels, overwrite=overwrite,
                progress=progress, select=select)
    except ValueError as exc:
        fail(str(exc))
    except (StoreError, SweepError, MemoryLimitError, BackendError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        click.echo("handopt: interrupted (SIGINT)", err=True)
        sys.exit(EXIT_SIGINT)
    for lv in s.levels:
        rounds = ", ".join(f"top {n} (winners to rank {d})" for n, d in lv.rounds)
        checks = ", ".join(f"top {n} (final winners to rank {d})" for n, d in lv.checks)
        click.echo(f"level {lv.index}: {lv.evaluated} designs in {lv.seconds:.1f} s"
                   + (f"; shortlists {rounds}" if rounds else "")
                   + (f"; grown for the final winners: {checks}" if checks else "") + f" -> {lv.path}", err=True)
    if s.interrupted:
        click.echo(f"handopt: interrupted ({s.interrupted}); finished results are kept. Resume by running the "
                   f"same command again.", err=True)
        sys.exit(EXIT_SIGINT if s.interrupted == "SIGINT" else EXIT_SIGTERM)
    click.echo(f"next: handopt rank {output}", err=True)
    if s.errors:
        click.echo(f"handopt: {s.errors} evaluations failed; their rows hold the error text", err=True)
        sys.exit(1)
