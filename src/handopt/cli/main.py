"""The ``handopt`` commands (thin: parsing, messages and exit codes; work is in the library).

Exit codes are :mod:`handopt.cli.common`'s: 0 success; 1 some evaluations failed
(recorded as rows); 2 bad config, bad usage or an unusable output; 130 interrupted by
Ctrl-C; 143 terminated by SIGTERM.
"""
from __future__ import annotations

import json
import os
import sys

import click

from handopt import __version__
from handopt.cli.common import (
    EXIT_ERRORS,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    MAX_JOBS,
    MAX_ROWS,
    MAX_SEED,
    HandoptGroup,
    emit,
    fail,
    finite,
    json_default,
    load_config,
    load_families,
    read_results,
    usable_cores,
)
from handopt.cli.motion import plan, simulate
from handopt.cli.objects import objects
from handopt.cli.optimize import optimize
from handopt.cli.plot import plot
from handopt.cli.refine import refine
from handopt.cli.score import score


def _version_text() -> str:
    FAMILIES = load_families()

    models = ", ".join(f"{f.name} model revision {f.revision}" for f in FAMILIES.values())
    return f"handopt {__version__} ({models})"


def _print_version(ctx, _param, value):
    if value and not ctx.resilient_parsing:
        click.echo(_version_text())
        ctx.exit()


@click.group(cls=HandoptGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_print_version,
              help="Show the version and each family's model revision, and exit.")
def main():
    """Batch design optimizer for planar robot hands.

    \b
    Typical use:
      handopt designs configs/modelw.yaml        # what would be evaluated
      handopt sweep configs/modelw.yaml -j 2     # evaluate into results.parquet/
      handopt rank results.parquet --top 10      # which designs win
      handopt inspect --design '{"topology": "RRP", ...}' --object T3 \\
          --pose 0 0.08 0 --command '{"left": [...], "right": [...]}'

    Plugin modules named in HANDOPT_PLUGINS (comma-separated) are imported with the
    built-in families, in this process and in every worker, to register families.
    """
    if os.environ.get("HANDOPT_PLUGINS"):
        load_families()  # a plugin that cannot load: one line now, not a traceback in a command


@main.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True)
@click.option("--list", "list_all", is_flag=True, help="List every design instead of counts per topology.")
def designs(config, fmt, list_all):
    """Show the designs CONFIG samples, without evaluating them."""
    cfg = load_config(config)
    import pandas as pd

    from handopt.families.base import design_record
    from handopt.families.registry import get
    from handopt.sweep.sampling import sample_designs

    ds = sample_designs(cfg)
    df = pd.DataFrame([design_record(d, get(d.family)) for d in ds])
    if list_all:
        df = df.dropna(axis=1, how="all")
        emit(df, fmt)
        return
    counts = df.groupby(["family", "topology"], sort=False).size().reset_index(name="designs")
    if fmt == "table":
        emit(counts, fmt)
        click.echo(f"total: {len(ds)} designs × {len(cfg.objects)} objects = {len(ds) * len(cfg.objects)} pairs")
    elif fmt == "json":
        click.echo(json.dumps({"total": len(ds), "objects": [o.key for o in cfg.objects],
                               "per_topology": counts.to_dict(orient="records")}, indent=1))
    else:
        emit(counts, fmt)


@main.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default="results.parquet", show_default=True, help="Results directory.")
@click.option("-j", "--jobs", type=int, default=None,
              help=f"Worker processes, 1 to {MAX_JOBS} [default: the usable cores ({usable_cores()} here), as "
                   "with -1]; loky only. With -j 1 the sweep runs in this process.")
@click.option("--limit", type=click.IntRange(min=1, max=MAX_ROWS),
              help="Only the first N designs in the config's order (by family, then topology: the first N of "
                   "a study are its one-joint fingers); see --sample for a sample of every topology.")
@click.option("--sample", type=click.IntRange(min=1, max=MAX_ROWS), metavar="N",
              help="About N designs: whole finger groups drawn at random (seeded by the config's seed) from "
                   "every topology in proportion to its share. A later run without it completes the study.")
@click.option("--designs", "designs_file", type=click.Path(dir_okay=True), metavar="FILE",
              help="Only the config's designs this list names by topology and parameters: the CSV or "
                   "JSON of `handopt rank`, or a results dataset (e.g. a coarse sweep's winners).")
@click.option("--seed", type=click.IntRange(min=0, max=MAX_SEED), help="Override the config's seed.")
@click.option("--overwrite", is_flag=True, help="Replace results of a different config in OUTPUT.")
@click.option("--progress/--no-progress", default=None,
              help="A progress bar, or none (default: a bar when stderr is a terminal, else a line "
                   "now and then with the pairs done, the share of the work and the time left).")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default="loky", show_default=True,
              help="loky: local worker processes; dask: a running Dask cluster (needs handopt[dask]).")
@click.option("--scheduler", metavar="tcp://HOST:PORT",
              help="Dask scheduler address (default: $DASK_SCHEDULER_ADDRESS).")
@click.option("--scheduler-file", type=click.Path(dir_okay=False),
              help="Dask scheduler file (as written by `dask scheduler --scheduler-file`).")
@click.option("--max-memory", default="4GiB", show_default=True, envvar="HANDOPT_MAX_MEMORY",
              help="Refuse a resolution needing more per worker (e.g. 2GiB, 512MiB, none); "
                   "env HANDOPT_MAX_MEMORY.")
@click.pass_context
def sweep(ctx, config, output, jobs, limit, sample, designs_file, seed, overwrite, progress, backend, scheduler,
          scheduler_file, max_memory):
    """Evaluate every (design, object) pair of CONFIG into a Parquet dataset.

    Re-running into the same OUTPUT resumes: finished pairs are skipped. Ctrl-C or
    SIGTERM stop the sweep, keeping every finished pair.

    To find a study's winners without scoring every design at full resolution, use
    `handopt optimize CONFIG` (a coarse screen, then shortlists at finer resolutions:
    its last level's rows are these rows for those designs); --designs sweeps a
    shortlist of your own.
    """
    import shlex

    try:
        cfg = load_config(config)
        if seed is not None:
            cfg = cfg.model_copy(update={"seed": seed})
        if not str(output).strip():
            fail("-o/--output: expected the path of a results directory, got an empty one")
        if jobs is not None and not (1 <= jobs <= MAX_JOBS or jobs == -1):
            fail(f"--jobs: expected a number of worker processes from 1 to {MAX_JOBS}, or -1 (the usable cores, "
                 f"{usable_cores()} here), got {jobs}")
        # After the config: numba's kernels, pandas and the backends take seconds to load,
        # and a mistyped config should not wait for them.
        from handopt.sweep.backends import BackendError
        from handopt.sweep.memory import MemoryLimitError, parse_size
        from handopt.sweep.runner import SweepError, run_sweep
        from handopt.sweep.selection import (
            SelectionError,
            read_design_list,
            select_designs,
        )
        from handopt.sweep.store import StoreError

        try:
            limit_bytes = parse_size(max_memory)
        except ValueError as exc:
            fail(f"--max-memory: {exc}")
        select = None
        if designs_file is not None:
            try:
                table, first_line = read_design_list(designs_file)
            except SelectionError as exc:
                fail(f"--designs {exc}")

            def select(ds):
                chosen = select_designs(ds, table, f"--designs {designs_file}", first_line)
                click.echo(f"handopt: --designs {designs_file}: {len(chosen)} of {len(ds)} designs", err=True)
                return chosen
        if sample is not None:
            if limit is not None:
                fail("give --sample or --limit, not both")
            from handopt.sweep.sampling import stratified_sample

            listed = select

            def select(ds):
                pool = listed(ds) if listed else ds
                chosen = stratified_sample(pool, sample, cfg.seed)
                topos = len({(d.family, d.topology) for d in chosen})
                click.echo(f"handopt: --sample {sample}: {len(chosen)} of {len(pool)} designs, whole finger groups "
                           f"from {topos} of {len({(d.family, d.topology) for d in pool})} topologies",
                           err=True)
                return chosen
        jobs_given = ctx.get_parameter_source("jobs") == click.core.ParameterSource.COMMANDLINE
        if backend == "dask":
            if scheduler and scheduler_file:
                fail("give --scheduler or --scheduler-file, not both")
            if jobs_given:
                click.echo("handopt: note: -j is ignored with --backend dask (the cluster's workers run the tasks)",
                           err=True)
        elif scheduler or scheduler_file:
            fail("--scheduler and --scheduler-file need --backend dask")
        try:
            workers = usable_cores() if jobs in (None, -1) else jobs  # affinity-aware, unlike joblib's -1
            s = run_sweep(cfg, output, jobs=workers, limit=limit, overwrite=overwrite, progress=progress,
                          backend=backend, max_memory=limit_bytes, scheduler=scheduler,
                          scheduler_file=scheduler_file, select=select)
        except (StoreError, SweepError, MemoryLimitError, BackendError, SelectionError) as exc:
            fail(str(exc))
    except KeyboardInterrupt:  # before or after the sweep proper: nothing half-done
        click.echo("handopt: interrupted (SIGINT)", err=True)
        sys.exit(EXIT_SIGINT)
    click.echo(f"{s.done} pairs evaluated, {s.skipped} already done, {s.errors} failed, "
               f"in {s.seconds:.1f} s -> {output}", err=True)
    if s.interrupted:
        again = ["handopt", "sweep", str(config), "-o", str(output)]
        again += ["--seed", str(seed)] if seed is not None else []
        again += ["--limit", str(limit)] if limit is not None else []
        again += ["--sample", str(sample)] if sample is not None else []
        again += ["--designs", str(designs_file)] if designs_file is not None else []
        again += ["-j", str(jobs)] if jobs_given and backend == "loky" else []
        if backend == "dask":
            again += ["--backend", "dask"]
            again += ["--scheduler", scheduler] if scheduler else []
            again += ["--scheduler-file", str(scheduler_file)] if scheduler_file else []
        click.echo(f"handopt: interrupted ({s.interrupted}); finished results are kept. Resume with: "
                   f"{shlex.join(again)}", err=True)
        sys.exit(EXIT_SIGINT if s.interrupted == "SIGINT" else EXIT_SIGTERM)
    if s.errors:
        n = len(s.dead_designs)
        died = f" ({n} design{'' if n == 1 else 's'} killed {'its' if n == 1 else 'their'} worker twice)" if n else ""
        click.echo(f"handopt: {s.errors} evaluations failed{died}; their rows hold the error text "
                   f"(handopt rank {output} shows n_errors)", err=True)
        sys.exit(EXIT_ERRORS)
    click.echo(f"next: handopt rank {output}", err=True)


@main.command()
@click.argument("results", type=click.Path())
@click.option("--metric", help="Sort key: a per-design metric column (default: the family's metric, H for serial, "
                                "stable_fraction for fractal).")
@click.option("--top", type=click.IntRange(min=1, max=MAX_ROWS), default=20, show_default=True,
              help="Show the best N designs of each family.")
@click.option("--family", help="Only this family's designs (a registered family: serial, fractal, or a plugin's).")
@click.option("--topology", help="Only this topology (e.g. RRP, or n3 for fractal depth 3).")
@click.option("--by-topology", is_flag=True, help="Summarise per topology: count, best, median.")
@click.option("--pareto", help="Comma-separated metrics: mark designs on their Pareto front.")
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json"]), default="table", show_default=True)
def rank(results, metric, top, family, topology, by_topology, pareto, fmt):
    """Rank the designs of a RESULTS dataset (per-design means over objects).

    With both families, each is ranked by its own metric: a table per family, or one CSV
    (the union of their columns) or one JSON array with the families one after the other.
    """
    _check_rank_metric(metric, pareto)
    import pandas as pd

    from handopt import rank as rk
    from handopt.families.registry import FAMILIES

    if family and family not in FAMILIES:
        fail(f"--family: expected one of {', '.join(FAMILIES)}, got {family!r}")
    rows = read_results(results)
    designs = rk.aggregate_designs(rows)
    if family:
        designs = designs[designs["family"] == family]
        if designs.empty:
            fail(f"{results}: no {family} designs")
    if topology:
        have = designs["topology"].unique().tolist()
        designs = designs[designs["topology"].str.upper() == topology.upper()]
        if designs.empty:
            fail(f"--topology {topology}: no such designs in {results} (have: {', '.join(sorted(have))})")
    cols = None
    if pareto is not None:
        cols = [c.strip() for c in pareto.split(",") if c.strip()]
        if not cols:
            fail(f"--pareto: expected comma-separated metric names such as H,cageable_fraction, got {pareto!r}")
    try:
        keep, left_out = rk.families_with(designs, metric, cols or [])
    except KeyError as exc:
        fail(exc.args[0])
    for fam, missing in left_out.items():
        click.echo(f"handopt: the {fam} designs are left out: {', '.join(missing)} "
                   f"{'is not a' if len(missing) == 1 else 'are not'} {fam} metric{'s' * (len(missing) > 1)}", err=True)
    unstarted = rk.missing_designs(rows, rk.expected_designs(results))
    if unstarted:  # designs without a row are in no aggregate: say so, or they vanish unnoticed
        click.echo(f"handopt: {unstarted}", err=True)
    expected = rk.expected_objects(results)
    docs = []  # csv/json: one document for all families (each ranked by its own metric)
    for fam, sub in keep.items():
        m = metric or rk.default_metric(fam)
        notes, short = rk.coverage(sub, fam, expected)
        for note in notes:
            click.echo(f"handopt: {note}", err=True)
        if fmt == "table":
            click.echo(f"# {fam} family, ranked by {m}" + ("" if metric else " (the family's default metric)"))
        if by_topology:
            _emit_part(rk.by_topology(sub, m), fmt, docs)
            continue
        ranked = rk.rank(sub, m)
        if cols:
            ranked = ranked.assign(pareto=rk.pareto_front(ranked, cols))
        shown = ranked.head(top)
        if fmt == "table":  # the header already names the family; keep the table narrow
            narrow = ("family", "valid") + (() if short.any() else ("n_objects",))
            shown = shown.drop(columns=[c for c in narrow if c in shown.columns])
        _emit_part(shown, fmt, docs)
    if docs:
        # one CSV header (the union of the families' columns, blank where a family has
        # none) or one JSON array: two documents in a row would not parse
        emit(pd.concat(docs, ignore_index=True, sort=False) if len(docs) > 1 else docs[0], fmt)


def _emit_part(df, fmt: str, docs: list):
    """A table prints at once under its family's header; csv/json parts wait in ``docs``."""
    if fmt == "table":
        emit(df, fmt)
    else:
        docs.append(df)


def _check_rank_metric(metric: str | None, pareto: str | None = None):
    """``rank --metric`` (and ``--pareto``) take per-design metric columns (the families'
    ``design_columns()``: their metrics, with H and H_norm for serial), not an id,
    topology or parameter column; anything else is one line, exit 2."""
    allowed = list(dict.fromkeys(c for fam in load_families().values() for c in fam.design_columns()))
    if metric is not None and metric not in allowed:
        fail(f"--metric: expected a metric column, one of {', '.join(allowed)}; got {metric!r}")
    bad = [c.strip() for c in (pareto or "").split(",") if c.strip() and c.strip() not in allowed]
    if bad:
        fail(f"--pareto: unknown metric(s) {', '.join(bad)} (expected metric columns from: {', '.join(allowed)})")


@main.command()
@click.option("--design", "design_text", required=True,
              help="Design JSON object (lengths up to 1 m, angles within ±180 deg, as in a config), or a "
                   "design_id (hex digits) of --config.")
@click.option("--object", "object_key", required=True,
              help="Built-in id/name (T3, square-50; see handopt objects) or an object file.")
@click.option("--pose", nargs=3, required=True, metavar="X Y THETA",
              help="Object pose (m m rad; '40 mm', '15 deg' accepted); x and y inside the config's pose box "
                   "(default: x -0.12 to 0.12, y -0.02 to 0.22 m).")
@click.option("--command", "command_text",
              help='Joint set points: {"left": [...], "right": [...]}, open or closed (serial; out-of-range '
                   'values are clamped, with a note).')
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="Resolution and constants.")
def inspect(design_text, object_key, pose, command_text, config_path):
    """Evaluate one design, object, pose and command; print JSON.

    Its "notes" list what was taken otherwise than given (set points clamped into their
    joint's range, an angle outside ±180 deg, a command a fractal design ignores).
    """
    from handopt.inspection import InspectError, inspect_design

    cfg = load_config(config_path) if config_path else None
    try:
        out = inspect_design(design_text, object_key, pose, command_text, cfg)
    except InspectError as exc:
        fail(str(exc))
    click.echo(json.dumps(finite(out), indent=1, default=json_default))


main.add_command(plot)
main.add_command(objects)
main.add_command(simulate)
main.add_command(plan)
main.add_command(score)
main.add_command(optimize)
main.add_command(refine)
