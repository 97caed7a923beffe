"""``handopt plot ranking`` and ``pareto``: figures of a results dataset."""
from __future__ import annotations

import click

from handopt.cli.common import MAX_ROWS, fail
from handopt.cli.plot.options import check_output, design_table, drawn, output_options, save


@click.command()
@click.argument("results", type=click.Path())
@click.option("--metric", help="Serial metric to plot [default: H]; a fractal metric plots only that one by depth.")
@click.option("--top", type=click.IntRange(min=0, max=MAX_ROWS), default=5, show_default=True,
              help="Designs to highlight.")
@output_options
def ranking(results, metric, top, output, size, dpi):
    """Serial designs' metric by topology (box + strip, colour = joint count), top designs
    starred; fractal designs' stability metrics by depth n."""
    P = check_output(output, size, dpi)
    designs = design_table(results)
    fig = drawn(P, P.ranking_figure, designs, metric, top, size=size)
    save(P, fig, output, dpi)


@click.command()
@click.argument("results", type=click.Path())
@click.option("--x", "x_metric", required=True, help="Metric on the x axis (maximised).")
@click.option("--y", "y_metric", required=True, help="Metric on the y axis (maximised).")
@click.option("--family", help="Only this family's designs (serial, fractal).")
@output_options
def pareto(results, x_metric, y_metric, family, output, size, dpi):
    """Per-design aggregates of two metrics with their Pareto front; prints the front."""
    P = check_output(output, size, dpi)
    from handopt.families.registry import FAMILIES

    if family and family not in FAMILIES:
        fail(f"--family: expected one of {', '.join(FAMILIES)}, got {family!r}")
    designs = design_table(results)
    if family:
        designs = designs[designs["family"] == family]
    fig, front = drawn(P, P.pareto_figure, designs, x_metric, y_metric, size=size)
    save(P, fig, output, dpi)
    click.echo(front[["design_id", "family", "topology", x_metric, y_metric]].to_string(
        index=False, float_format=lambda v: f"{v:.4g}"))
