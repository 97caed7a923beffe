"""``handopt plot trajectories``, ``endpoints`` and ``plan``: quasi-static motion on a
serial design's energy maps (docs/model.md §11)."""
from __future__ import annotations

import click

from handopt.cli.common import fail
from handopt.cli.plot.options import (
    CONFIG,
    OBJECT,
    SERIAL_DESIGN,
    check_output,
    drawn,
    maps_of,
    motion_case,
    note,
    orientation,
    output_options,
    save,
)


@click.command()
@SERIAL_DESIGN
@OBJECT
@click.option("--command", "command_text", required=True,
              help='Set points {"left": [...], "right": [...]}, or open / closed.')
@click.option("--theta", default="0", show_default=True,
              help="Orientation of the starts (rad; '30 deg' accepted), snapped to the pose grid's.")
@CONFIG
@output_options
def trajectories(design_text, object_key, command_text, theta, config_path, output, size, dpi):
    """Quasi-static walks of the object under one command from a 6 x 5 grid of starts.

    The starts cover the test box at one orientation; the paths are drawn over the
    command's energy map at that orientation, rest poses red, escapes orange (serial
    designs; docs/model.md §11).
    """
    import math

    import numpy as np

    P = check_output(output, size, dpi)
    _, case = motion_case(P, design_text, object_key, config_path, "trajectories")
    th = orientation(theta)
    _, _, nodes = drawn(P, P.parse_command, command_text, case.fm, note)
    maps = maps_of(P, case, np.array([nodes], np.int64))  # the command is the row after the sampled ones
    g = maps.grid
    t = g.theta_index(th)
    if g.period and abs(math.remainder(th - g.thetas[t], g.period)) > 1e-9:
        note(f"--theta {th:g} rad is taken as the grid's orientation {g.thetas[t]:.6g} rad "
              f"({math.degrees(g.thetas[t]):.0f} deg)")
    from handopt.plot.motion import trajectories_figure

    fig, _ = trajectories_figure(case, maps, maps.n_sampled, theta_index=t, size=size)
    save(P, fig, output, dpi)


@click.command()
@SERIAL_DESIGN
@OBJECT
@CONFIG
@output_options
def endpoints(design_text, object_key, config_path, output, size, dpi):
    """Histogram of endpoint energy shares: 6 x 5 starts x every sampled command.

    The study's Fig. 4A in simulation: where on its command's energy range each walk
    comes to rest (serial designs; docs/model.md §11). Prints the counts and the share
    of endpoints below 10 % of the energy range.
    """
    P = check_output(output, size, dpi)
    _, case = motion_case(P, design_text, object_key, config_path, "endpoints")
    from handopt.plot.motion import endpoint_report, endpoints_figure

    fig, ep = endpoints_figure(case, maps_of(P, case), size=size)
    save(P, fig, output, dpi)
    for line in endpoint_report(ep):
        click.echo(line)


@click.command(name="plan")
@SERIAL_DESIGN
@OBJECT
@click.option("--from", "start", nargs=3, required=True, metavar="X Y THETA",
              help="Start pose (m m rad; '40 mm', '15 deg' accepted), snapped to the pose grid.")
@click.option("--to", "goal", nargs=3, metavar="X Y THETA", help="Goal pose, snapped to the pose grid.")
@click.option("--rotate", help="Goal: turn the object by this angle (deg; '0.5 rad' accepted), a whole number of "
                               "θ steps of the pose grid, counter-clockwise positive.")
@CONFIG
@output_options
def plan_(design_text, object_key, start, goal, rotate, config_path, output, size, dpi):
    """The object's rest poses along the shortest plan (fewest command switches).

    A plan is a sequence of safe command switches between caged rest states (docs/model.md
    §11) from the start to a goal pose (--to) or a rotation (--rotate). Prints the steps;
    exit 1 with the reason when there is no plan.
    """
    P = check_output(output, size, dpi)
    cfg, case = motion_case(P, design_text, object_key, config_path, "plan")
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
        note(msg)
    maps, s0, sg, steps = got.maps, got.start, got.goal, got.steps
    save(P, plan_figure(case, maps, s0, steps, goal=sg, size=size), output, dpi)
    for line in plan_report(maps, steps):
        click.echo(line)
