"""What every ``handopt plot`` command shares: its options, the design, object and pose
as ``handopt inspect`` resolves them, the output checks, and saving.

Only click is imported at module level (see :mod:`handopt.cli.plot`). Exit code 2 for bad
input, unusable output or missing matplotlib.
"""
from __future__ import annotations

import click

from handopt.cli.common import MAX_PIXELS, fail, load_config, read_results

MISSING_MPL = "plotting needs matplotlib: pip install 'handopt[plot]'"


def plot_module():
    """:mod:`handopt.plot`, imported now; one line and exit 2 without matplotlib."""
    try:
        import matplotlib  # noqa: F401  (an explicit probe: other ImportErrors are real bugs)
    except ImportError:
        fail(MISSING_MPL)
    from handopt import plot

    return plot


def output_options(f):
    f = click.option("--dpi", type=click.FloatRange(min=10, max=MAX_PIXELS), default=None,
                     help=f"Pixels per inch of PNGs, at least 10; the raster's width and height are at most "
                          f"{MAX_PIXELS:,} px each [default: 100].")(f)
    # in inches, not pixels: "--size 800 600" asked for an 80,000 x 60,000 px raster
    f = click.option("--size", nargs=2, type=click.FloatRange(min=1, max=50), default=None, metavar="W H",
                     help="Figure size in inches, 1 to 50 [default: 8 6, i.e. 800 x 600 px at 100 dpi].")(f)
    f = click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                     help="Image file: PNG, or SVG when the name ends in .svg.")(f)
    return f


def check_output(path: str, size=None, dpi=None):
    """:mod:`handopt.plot` (as :func:`plot_module`), once the output's name and directory
    and the raster's pixels (``size`` in inches times ``dpi``) are checked, before any
    work; one line and exit 2 if unusable."""
    import os

    P = plot_module()  # first: the checks below read matplotlib's figure defaults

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
    return P


def drawn(P, make, *args, **kwargs):
    """``make(*args, **kwargs)``, a :class:`handopt.plot.PlotError` as one line and exit 2."""
    try:
        return make(*args, **kwargs)
    except P.PlotError as exc:
        fail(str(exc))


def save(P, fig, path, dpi):
    """Write ``fig`` to ``path`` and say so on stderr; one line and exit 2 if it cannot."""
    try:
        P.save(fig, path, dpi)
    except OSError as exc:
        fail(f"-o {path}: cannot write ({exc.strerror or exc})")
    click.echo(f"handopt: wrote {path}", err=True)


def note(msg: str):
    """A note on stderr (an input taken other than as written)."""
    click.echo(f"handopt: note: {msg}", err=True)


def model(design_text, object_key, config_path):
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


def pose_arg(values, cfg):
    """The pose as ``handopt inspect`` takes it: x and y in the config's pose box."""
    from handopt.inspection import InspectError, parse_pose

    try:
        q, notes = parse_pose(values, cfg)
    except InspectError as exc:
        fail(str(exc))
    for msg in notes:
        note(msg)
    return q


def serial_case(P, design, shape, st, kind):
    """The energy maps of a design whose family has them, or one line and exit 2."""
    from handopt.families.registry import FAMILIES, get

    if not get(design.family).energy_maps:
        have = " or ".join(f.name for f in FAMILIES.values() if f.energy_maps)
        fail(f"plot {kind} needs a design with energy maps ({have}); {design.family} hands have none "
             "(use plot design for them)")
    return drawn(P, P.serial_case, design, shape, st)


def design_table(path):
    """Per-design aggregates of a results dataset, as ``handopt rank`` reads it."""
    from handopt.rank import aggregate_designs

    return aggregate_designs(read_results(path))


DESIGN = click.option("--design", "design_text", required=True,
                      help="Design JSON (serial or {\"family\": \"fractal\", \"n\": 3}), or a design_id of --config.")
# energy maps and wrench hulls are the serial family's: no fractal example in their help
SERIAL_DESIGN = click.option("--design", "design_text", required=True,
                             help="Serial design JSON ({\"topology\": \"RR\", \"palm\": ..., \"d\": [...], "
                                  "\"phi\": [...]}), or a design_id of --config.")
OBJECT = click.option("--object", "object_key", required=True, help="Built-in id/name (T3) or an object file.")
CONFIG = click.option("--config", "config_path", type=click.Path(dir_okay=False),
                      help="Resolution and constants (default: the built-in defaults).")
POSE = click.option("--pose", nargs=3, required=True, metavar="X Y THETA",
                    help="Object pose (m m rad; '40 mm', '15 deg' accepted); x and y inside the config's "
                         "pose box (default: x -0.12 to 0.12, y -0.02 to 0.22 m).")


def motion_case(P, design_text, object_key, config_path, kind):
    """(cfg, SerialCase) of a serial design, or one line and exit 2."""
    cfg, d, shape, st = model(design_text, object_key, config_path)
    return cfg, serial_case(P, d, shape, st, kind)


def maps_of(P, case, extra=None):
    """The design maps of ``case`` (plus the ``extra`` command rows), or one line and exit 2."""
    from handopt.plot.motion import case_maps

    return drawn(P, case_maps, case, extra)


def orientation(theta: str) -> float:
    """``--theta`` as radians in the first symmetry period's convention, notes printed."""
    import math

    from handopt.inspection import wrap_angle
    from handopt.units import UnitError, parse_angle

    try:
        th = parse_angle(theta)
    except (UnitError, OverflowError, ValueError) as exc:
        fail(f"--theta: {exc}")
    if not math.isfinite(th):
        fail(f"--theta: expected a finite angle, got {th!r}")
    th, notes = wrap_angle(th, "--theta")
    for msg in notes:
        note(msg)
    return th
