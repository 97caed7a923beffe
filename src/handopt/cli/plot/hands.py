"""``handopt plot design``, ``energy`` and ``wrench``: one design on one object."""
from __future__ import annotations

import click

from handopt.cli.plot.options import (
    CONFIG,
    DESIGN,
    OBJECT,
    POSE,
    SERIAL_DESIGN,
    check_output,
    drawn,
    model,
    note,
    orientation,
    output_options,
    pose_arg,
    save,
    serial_case,
)


@click.command()
@DESIGN
@OBJECT
@POSE
@click.option("--command", "command_text",
              help='Set points {"left": [...], "right": [...]}, or open / closed [default: closed]. Serial only.')
@CONFIG
@output_options
def design(design_text, object_key, pose, command_text, config_path, output, size, dpi):
    """The hand to scale with its fingers settled on the object at a pose.

    Serial: palm and link capsules, R/P joints, the open configuration dotted. Fractal:
    both tree fingers after the grasp, the contacts and their forces on the object.
    """
    P = check_output(output, size, dpi)
    cfg, d, shape, st = model(design_text, object_key, config_path)
    q = pose_arg(pose, cfg)
    fig = drawn(P, P.any_design_figure, d, shape, st, q, command_text, size=size, note=note)
    save(P, fig, output, dpi)


@click.command()
@SERIAL_DESIGN
@OBJECT
@click.option("--command", "command_text", required=True,
              help='Set points {"left": [...], "right": [...]}, or open / closed.')
@click.option("--theta", default="0", show_default=True, help="Object orientation (rad; '30 deg' accepted).")
@CONFIG
@output_options
def energy(design_text, object_key, command_text, theta, config_path, output, size, dpi):
    """Heatmap of E over (x, y) at one orientation for one command (serial designs).

    Grey cells are infeasible poses, arrows the wrench (fx, fy), red outlines the caged
    poses; the hand is drawn open.
    """
    P = check_output(output, size, dpi)
    _, d, shape, st = model(design_text, object_key, config_path)
    th = orientation(theta)
    case = serial_case(P, d, shape, st, "energy")
    fig, _ = drawn(P, P.energy_figure, case, command_text, th, size=size, note=note)
    save(P, fig, output, dpi)


@click.command()
@SERIAL_DESIGN
@OBJECT
@POSE
@CONFIG
@output_options
def wrench(design_text, object_key, pose, config_path, output, size, dpi):
    """Wrench points of all sampled commands at one pose, their hull and ball (serial).

    3-D (fx, fy, tau/L), or 2-D (fx, fy) for circles; caged commands highlighted. The
    ball radius r(W) (the pose's manipulability, as ``inspect`` reports it) is printed.
    """
    P = check_output(output, size, dpi)
    cfg, d, shape, st = model(design_text, object_key, config_path)
    q = pose_arg(pose, cfg)
    case = serial_case(P, d, shape, st, "wrench")
    fig, data = P.wrench_figure(case, q, size=size)
    save(P, fig, output, dpi)
    click.echo(f"radius: {data['radius']:.6g} N ({len(data['W'])} wrench points, "
               f"{int(data['caged'].sum())} caged, feasible: {str(data['feasible']).lower()})")
