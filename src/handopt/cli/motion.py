"""``handopt simulate`` and ``handopt plan``: quasi-static motion and plans (serial hands).

Thin click wrappers over :mod:`handopt.manipulation`. Exit 2 for bad input (one line);
``plan`` exits 1 with the reason when no plan exists.
"""
from __future__ import annotations

import json
import math

import click

from handopt.cli.common import EXIT_ERRORS, fail, finite, json_default, load_config

__all__ = ["simulate", "plan"]

_DESIGN = click.option("--design", "design_text", required=True,
                       help="Serial design JSON object, or a design_id (hex digits) of --config.")
_OBJECT = click.option("--object", "object_key", required=True,
                       help="Built-in id/name (T3, square-50; see handopt objects) or an object file.")
_FROM = click.option("--from", "start", nargs=3, required=True, metavar="X Y THETA",
                     help="Start pose (m m rad; '40 mm', '15 deg' accepted) inside the config's pose box; "
                          "the nearest grid pose is used (with a note).")
_CONFIG = click.option("--config", "config_path", type=click.Path(dir_okay=False),
                       help="Resolution, constants (eps_move, eps_cage) and seed (the sampled commands).")
_FORMAT = click.option("--format", "fmt", type=click.Choice(["json", "table"]), default="json", show_default=True)


def _deg(v: float) -> str:
    return f"{math.degrees(v):8.2f}"


@click.command()
@_DESIGN
@_OBJECT
@click.option("--command", "command_text", required=True,
              help='Joint set points {"left": [...], "right": [...]} (snapped to the joint grid), open or closed.')
@_FROM
@_CONFIG
@_FORMAT
def simulate(design_text, object_key, command_text, start, config_path, fmt):
    """Move the object quasi-statically under one command from a start pose.

    From the start grid pose the object steps to the lowest of its 26 grid neighbours
    while that lowers the hand's energy by more than eps_move, and stops at a rest pose
    or escapes at the border of the pose box (docs/model.md §11). Prints the path
    (poses, energies), the outcome and the endpoint energy share.
    """
    from handopt.inspection import InspectError
    from handopt.manipulation import simulate_design

    cfg = load_config(config_path) if config_path else None
    try:
        out = simulate_design(design_text, object_key, command_text, start, cfg)
    except InspectError as exc:
        fail(str(exc))
    if fmt == "json":
        click.echo(json.dumps(finite(out), indent=1, default=json_default))
        return
    click.echo(f"# {out['topology']} {out['design_id']} on {out['object']}: {out['outcome']} after "
               f"{out['steps']} steps")
    click.echo(f"{'step':>4} {'x (mm)':>8} {'y (mm)':>8} {'θ (deg)':>8} {'energy (J)':>12}")
    for k, p in enumerate(out["path"]):
        click.echo(f"{k:4d} {p['x'] * 1e3:8.1f} {p['y'] * 1e3:8.1f} {_deg(p['theta_unwrapped'])} {p['energy']:12.6g}")
    if out["outcome"] == "rest":
        click.echo(f"rest: {out['grasp']} grasp, {'caged' if out['caged'] else 'not caged'}, endpoint energy "
                   f"share {out['energy_share']:.1f} %")
    for n in out["notes"]:
        click.echo(f"note: {n}")


@click.command()
@_DESIGN
@_OBJECT
@_FROM
@click.option("--to", "to", nargs=3, metavar="X Y THETA", help="Goal pose (as --from): the last rest pose.")
@click.option("--rotate", "rotate", metavar="DEG",
              help="Goal: turn the object by this angle (deg; '90 deg', '1.57 rad' accepted), unwrapped, "
                   "positive counter-clockwise.")
@_CONFIG
@_FORMAT
def plan(design_text, object_key, start, to, rotate, config_path, fmt):
    """The fewest command switches that move the object to a goal while caging it.

    States are caged rest poses of the sampled commands; a switch is safe when the
    object's quasi-static motion under the new command ends in a state (docs/model.md
    §11). Exit 1, with the reason, when no plan exists (not caged at the start, goal
    unreachable).
    """
    from handopt.inspection import InspectError
    from handopt.manipulation import NoPlan, plan_design

    cfg = load_config(config_path) if config_path else None
    try:
        out = plan_design(design_text, object_key, start, to=to, rotate=rotate, cfg=cfg)
    except InspectError as exc:
        fail(str(exc))
    except NoPlan as exc:
        fail(f"no plan: {exc}", EXIT_ERRORS)
    if fmt == "json":
        click.echo(json.dumps(finite(out), indent=1, default=json_default))
        return
    click.echo(f"# {out['topology']} {out['design_id']} on {out['object']}: {len(out['steps'])} commands, "
               f"{out['switches']} switches")
    click.echo(f"{'step':>4} {'x (mm)':>8} {'y (mm)':>8} {'θ (deg)':>8} {'grasp':>6}  command")
    for s in out["steps"]:
        p = s["rest_pose"]
        cmd = json.dumps({k: [round(v, 6) for v in vs] for k, vs in s["command"].items()})
        click.echo(f"{s['step']:4d} {p['x'] * 1e3:8.1f} {p['y'] * 1e3:8.1f} {_deg(p['theta_unwrapped'])} "
                   f"{s['grasp']:>6}  {cmd}")
    for n in out["notes"]:
        click.echo(f"note: {n}")

