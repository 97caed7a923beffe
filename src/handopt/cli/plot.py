"""``handopt plot KIND``: figures of designs, energy maps, wrench hulls and rankings.

Only click is imported here: ``handopt --help`` and every other command must not pay for
(or need) matplotlib, so the figure code in :mod:`handopt.plot` is imported when a plot
is actually drawn. Exit code 2 for bad input, unusable output or missing matplotlib.
"""
from __future__ import annotations

import click

from handopt.cli.common import MAX_PIXELS, MAX_ROWS, HandoptGroup, fail, load_config, read_results

MISSING_MPL = "plotting needs matplotlib: pip install 'handopt[plot]'"


def _plot_module():
    try:
        import matplotlib  # noqa: F401  (an explicit probe: other ImportErrors are real bugs)
    except ImportError:
        fail(MISSING_MPL)
    from handopt import plot

    return plot


def _output_options(f):
    f = click.option("--dpi", type=click.FloatRange(min=10, max=MAX_PIXELS), default=None,
                     help=f"Pixels per inch of PNGs, at least 10; the raster's width and height are at most "
                          f"{MAX_PIXELS:,} px each [default: 100].")(f)
    # in inches, not pixels: "--size 800 600" asked for an 80,000 x 60,000 px raster
    f = click.option("--size", nargs=2, type=click.FloatRange(min=1, max=50), default=None, metavar="W H",
                     help="Figure size in inches, 1 to 50 [default: 8 6, i.e. 800 x 600 px at 100 dpi].")(f)
    f = click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                     help="Image file: PNG, or SVG when the name ends in .svg.")(f)
    return f


def _check_output(path: str, size=None, dpi=None):
    """The output's name and directory, and the raster's pixels (``size`` in inches
    times ``dpi``), before any work; one line and exit 2 if unusable."""
    import os

    from handopt.plot.figure import DEFAULT_DPI, DEFAULT_SIZE

    w, h = size or DEFAULT_SIZE
    d = dpi or DEFAULT_DPI
    if max(w, h) * d > MAX_PIXELS:
        most = int(MAX_PIXELS // max(w, h))
        fail(f"--dpi {d:g} at --size {w:g} {h:g} (inches) makes a {w * d:,.0f} x {h * d:,.0f} px image: expected "
             f"at most {MAX_PIXELS:,} px a side, i.e. --dpi 10 to {most} at this size")
    ext = os.path.splitext(path)[1].lower()
    if ext not in ("", ".png", ".svg"):
        fail(f"-o {path}: expected a .png or .svg file name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        fail(f"-o {path}: directory {parent} does not exist")


def _save(P, fig, path, dpi):
    try:
        P.save(fig, path, dpi)
    except OSError as exc:
        fail(f"-o {path}: cannot write ({exc.strerror or exc})")
    click.echo(f"handopt: wrote {path}", err=True)


def _note(msg: str):
    click.echo(f"handopt: note: {msg}", err=True)


def _model(design_text, object_key, config_path):
    """(cfg, Design, Shape, the design family's settings) as ``handopt inspect`` resolves them."""
    from handopt.families.registry import get
    from handopt.inspection import (
        InspectError,
        default_config,
        load_shape,
        parse_design,
    )

    cfg = load_config(config_path) if config_path else None
    try:
        design = parse_design(design_text, cfg)
        shape = load_shape(object_key)
    except InspectError as exc:
        fail(str(exc))
    cfg = cfg or default_config()
    return cfg, design, shape, get(design.family).settings(cfg)


def _pose(values, cfg):
    """The pose as ``handopt inspect`` takes it: x and y in the config's pose box."""
    from handopt.inspection import InspectError, parse_pose

    try:
        q, notes = parse_pose(values, cfg)
    except InspectError as exc:
        fail(str(exc))
    for msg in notes:
        _note(msg)
    return q


def _serial_case(P, design, shape, st, kind):
    from handopt.families.registry import FAMILIES, get

    if not get(design.family).energy_maps:
        have = " or ".join(f.name for f in FAMILIES.values() if f.energy_maps)
        fail(f"plot {kind} needs a design with energy maps ({have}); {design.family} hands have none "
             "(use plot design for them)")
    try:
        return P.serial_case(design, shape, st)
    except P.PlotError as exc:
        fail(str(exc))


def _designs(path):
    from handopt.rank import aggregate_designs

    return aggregate_designs(read_results(path))


_DESIGN = click.option("--design", "design_text", required=True,
                       help="Design JSON (serial or {\"family\": \"fractal\", \"n\": 3}), or a design_id of --config.")
# energy maps and wrench hulls are the serial family's: no fractal example in their help
_SERIAL_DESIGN = click.option("--design", "design_text", required=True,
                              help="Serial design JSON ({\"topology\": \"RR\", \"palm\": ..., \"d\": [...], "
                                   "\"phi\": [...]}), or a design_id of --config.")
_OBJECT = click.option("--object", "object_key", required=True, help="Built-in id/name (T3) or an object file.")
_CONFIG = click.option("--config", "config_path", type=click.Path(dir_okay=False),
                       help="Resolution and constants (default: the built-in defaults).")
_POSE = click.option("--pose", nargs=3, required=True, metavar="X Y THETA",
                     help="Object pose (m m rad; '40 mm', '15 deg' accepted); x and y inside the config's "
                          "pose box (default: x -0.12 to 0.12, y -0.02 to 0.22 m).")


@click.group(cls=HandoptGroup)
def plot():
    """Draw figures: a hand on an object, energy maps, wrench hulls, rankings, Pareto fronts.

    \b
    Needs matplotlib (pip install 'handopt[plot]'). Examples:
      handopt plot design --design '{"topology": "RRP", "palm": 0.08, "d": [0.05, 0.04, 0.03], "phi": [0, 0, 0]}' \\
          --object T3 --pose 0 0.06 0 -o hand.png
      handopt plot ranking results.parquet -o ranking.svg
    """


@plot.command()
@_DESIGN
@_OBJECT
@_POSE
@click.option("--command", "command_text",
              help='Set points {"left": [...], "right": [...]}, or open / closed [default: closed]. Serial only.')
@_CONFIG
@_output_options
def design(design_text, object_key, pose, command_text, config_path, output, size, dpi):
    """The hand to scale with its fingers settled on the object at a pose.

    Serial: palm and link capsules, R/P joints, the open configuration dotted. Fractal:
    both tree fingers after the grasp, the contacts and their forces on the object.
    """
    P = _plot_module()
    _check_output(output, size, dpi)
    cfg, d, shape, st = _model(design_text, object_key, config_path)
    q = _pose(pose, cfg)
    try:
        fig = P.any_design_figure(d, shape, st, q, command_text, size=size, note=_note)
    except P.PlotError as exc:
        fail(str(exc))
    _save(P, fig, output, dpi)


@plot.command()
@_SERIAL_DESIGN
@_OBJECT
@click.option("--command", "command_text", required=True,
              help='Set points {"left": [...], "right": [...]}, or open / closed.')
@click.option("--theta", default="0", show_default=True, help="Object orientation (rad; '30 deg' accepted).")
@_CONFIG
@_output_options
def energy(design_text, object_key, command_text, theta, config_path, output, size, dpi):
    """Heatmap of E over (x, y) at one orientation for one command (serial designs).

    Grey cells are infeasible poses, arrows the wrench (fx, fy), red outlines the caged
    poses; the hand is drawn open.
    """
    import math

    from handopt.inspection import wrap_angle
    from handopt.units import UnitError, parse_angle

    P = _plot_module()
    _check_output(output, size, dpi)
    _, d, shape, st = _model(design_text, object_key, config_path)
    try:
        th = parse_angle(theta)
    except (UnitError, OverflowError, ValueError) as exc:
        fail(f"--theta: {exc}")
    if not math.isfinite(th):
        fail(f"--theta: expected a finite angle, got {th!r}")
    th, notes = wrap_angle(th, "--theta")
    for msg in notes:
        _note(msg)
    case = _serial_case(P, d, shape, st, "energy")
    try:
        fig, _ = P.energy_figure(case, command_text, th, size=size, note=_note)
    except P.PlotError as exc:
        fail(str(exc))
    _save(P, fig, output, dpi)


@plot.command()
@_SERIAL_DESIGN
@_OBJECT
@_POSE
@_CONFIG
@_output_options
def wrench(design_text, object_key, pose, config_path, output, size, dpi):
    """Wrench points of all sampled commands at one pose, their hull and ball (serial).

    3-D (fx, fy, tau/L), or 2-D (fx, fy) for circles; caged commands highlighted. The
    ball radius r(W) (the pose's manipulability, as ``inspect`` reports it) is printed.
    """
    P = _plot_module()
    _check_output(output, size, dpi)
    cfg, d, shape, st = _model(design_text, object_key, config_path)
    q = _pose(pose, cfg)
    case = _serial_case(P, d, shape, st, "wrench")
    fig, data = P.wrench_figure(case, q, size=size)
    _save(P, fig, output, dpi)
    click.echo(f"radius: {data['radius']:.6g} N ({len(data['W'])} wrench points, "
               f"{int(data['caged'].sum())} caged, feasible: {str(data['feasible']).lower()})")


@plot.command()
@click.argument("results", type=click.Path())
@click.option("--metric", help="Serial metric to plot [default: H]; a fractal metric plots only that one by depth.")
@click.option("--top", type=click.IntRange(min=0, max=MAX_ROWS), default=5, show_default=True,
              help="Designs to highlight.")
@_output_options
def ranking(results, metric, top, output, size, dpi):
    """Serial designs' metric by topology (box + strip, colour = joint count), top designs
    starred; fractal designs' stability metrics by depth n."""
    P = _plot_module()
    _check_output(output, size, dpi)
    designs = _designs(results)
    try:
        fig = P.ranking_figure(designs, metric, top, size=size)
    except P.PlotError as exc:
        fail(str(exc))
    _save(P, fig, output, dpi)


@plot.command()
@click.argument("results", type=click.Path())
@click.option("--x", "x_metric", required=True, help="Metric on the x axis (maximised).")
@click.option("--y", "y_metric", required=True, help="Metric on the y axis (maximised).")
@click.option("--family", help="Only this family's designs (serial, fractal).")
@_output_options
def pareto(results, x_metric, y_metric, family, output, size, dpi):
    """Per-design aggregates of two metrics with their Pareto front; prints the front."""
    P = _plot_module()
    _check_output(output, size, dpi)
    from handopt.families.registry import FAMILIES

    if family and family not in FAMILIES:
        fail(f"--family: expected one of {', '.join(FAMILIES)}, got {family!r}")
    designs = _designs(results)
    if family:
        designs = designs[designs["family"] == family]
    try:
        fig, front = P.pareto_figure(designs, x_metric, y_metric, size=size)
    except P.PlotError as exc:
        fail(str(exc))
    _save(P, fig, output, dpi)
    click.echo(front[["design_id", "family", "topology", x_metric, y_metric]].to_string(
        index=False, float_format=lambda v: f"{v:.4g}"))


# ------------------------------------------------------------------ quasi-static motion (§11)
def _motion_case(design_text, object_key, config_path, kind):
    """(cfg, plot module, SerialCase) of a serial design, or one line and exit 2."""
    P = _plot_module()
    cfg, d, shape, st = _model(design_text, object_key, config_path)
    return cfg, P, _serial_case(P, d, shape, st, kind)


def _maps(P, case, extra=None):
    from handopt.plot.motion import case_maps

    try:
        return case_maps(case, extra)
    except P.PlotError as exc:
        fail(str(exc))


@plot.command()
@_SERIAL_DESIGN
@_OBJECT
@click.option("--command", "command_text", required=True,
              help='Set points {"left": [...], "right": [...]}, or open / closed.')
@click.option("--theta", default="0", show_default=True,
              help="Orientation of the starts (rad; '30 deg' accepted), snapped to the pose grid's.")
@_CONFIG
@_output_options
def trajectories(design_text, object_key, command_text, theta, config_path, output, size, dpi):
    """Quasi-static walks of the object under one command from a 6 x 5 grid of starts.

    The starts cover the test box at one orientation; the paths are drawn over the
    command's energy map at that orientation, rest poses red, escapes orange (serial
    designs; docs/model.md §11).
    """
    import math

    import numpy as np

    from handopt.inspection import wrap_angle
    from handopt.units import UnitError, parse_angle

    _check_output(output, size, dpi)
    _, P, case = _motion_case(design_text, object_key, config_path, "trajectories")
    try:
        th = parse_angle(theta)
    except (UnitError, OverflowError, ValueError) as exc:
        fail(f"--theta: {exc}")
    if not math.isfinite(th):
        fail(f"--theta: expected a finite angle, got {th!r}")
    th, notes = wrap_angle(th, "--theta")
    for msg in notes:
        _note(msg)
    try:
        _, _, nodes = P.parse_command(command_text, case.fm, _note)
    except P.PlotError as exc:
        fail(str(exc))
    maps = _maps(P, case, np.array([nodes], np.int64))  # the command is the row after the sampled ones
    g = maps.grid
    t = g.theta_index(th)
    if g.period and abs(math.remainder(th - g.thetas[t], g.period)) > 1e-9:
        _note(f"--theta {th:g} rad is taken as the grid's orientation {g.thetas[t]:.6g} rad "
              f"({math.degrees(g.thetas[t]):.0f} deg)")
    from handopt.plot.motion import trajectories_figure

    fig, _ = trajectories_figure(case, maps, maps.n_sampled, theta_index=t, size=size)
    _save(P, fig, output, dpi)


@plot.command()
@_SERIAL_DESIGN
@_OBJECT
@_CONFIG
@_output_options
def endpoints(design_text, object_key, config_path, output, size, dpi):
    """Histogram of endpoint energy shares: 6 x 5 starts x every sampled command.

    The study's Fig. 4A in simulation: where on its command's energy range each walk
    comes to rest (serial designs; docs/model.md §11). Prints the counts and the share
    of endpoints below 10 % of the energy range.
    """
    _check_output(output, size, dpi)
    _, P, case = _motion_case(design_text, object_key, config_path, "endpoints")
    from handopt.plot.motion import endpoint_report, endpoints_figure

    fig, ep = endpoints_figure(case, _maps(P, case), size=size)
    _save(P, fig, output, dpi)
    for line in endpoint_report(ep):
        click.echo(line)


@plot.command(name="plan")
@_SERIAL_DESIGN
@_OBJECT
@click.option("--from", "start", nargs=3, required=True, metavar="X Y THETA",
              help="Start pose (m m rad; '40 mm', '15 deg' accepted), snapped to the pose grid.")
@click.option("--to", "goal", nargs=3, metavar="X Y THETA", help="Goal pose, snapped to the pose grid.")
@click.option("--rotate", help="Goal: turn the object by this angle (deg; '0.5 rad' accepted), a whole number of "
                               "θ steps of the pose grid, counter-clockwise positive.")
@_CONFIG
@_output_options
def plan_(design_text, object_key, start, goal, rotate, config_path, output, size, dpi):
    """The object's rest poses along the shortest plan (fewest command switches).

    A plan is a sequence of safe command switches between caged rest states (docs/model.md
    §11) from the start to a goal pose (--to) or a rotation (--rotate). Prints the steps;
    exit 1 with the reason when there is no plan.
    """
    _check_output(output, size, dpi)
    cfg, P, case = _motion_case(design_text, object_key, config_path, "plan")
    from handopt.inspection import InspectError
    from handopt.manipulation import NoPlan, plan_request
    from handopt.plot.motion import plan_figure, plan_report

    try:
        got = plan_request(design_text, object_key, start, to=goal, rotate=rotate, cfg=cfg)
    except InspectError as exc:
        fail(str(exc))
    except NoPlan as exc:
        fail(f"no plan: {exc}", 1)
    for msg in got.report["notes"]:
        _note(msg)
    maps, s0, sg, steps = got.maps, got.start, got.goal, got.steps
    _save(P, plan_figure(case, maps, s0, steps, goal=sg, size=size), output, dpi)
    for line in plan_report(maps, steps):
        click.echo(line)
