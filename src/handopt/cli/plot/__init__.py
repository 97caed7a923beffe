"""``handopt plot KIND``: figures of designs, energy maps, wrench hulls, rankings and
quasi-static motion.

Only click is imported by this package: ``handopt --help`` and every other command must
not pay for (or need) matplotlib, so the figure code in :mod:`handopt.plot` is imported
when a plot is actually drawn. Exit code 2 for bad input, unusable output or missing
matplotlib.

========================  ==============================================
:mod:`.options`           the shared options, input and output checks
:mod:`.hands`             ``design``, ``energy``, ``wrench``
:mod:`.results`           ``ranking``, ``pareto``
:mod:`.motion`            ``trajectories``, ``endpoints``, ``plan``
========================  ==============================================
"""
from __future__ import annotations

import click

from handopt.cli.common import HandoptGroup
from handopt.cli.plot.hands import design, energy, wrench
from handopt.cli.plot.motion import endpoints, plan_, trajectories
from handopt.cli.plot.results import pareto, ranking


@click.group(cls=HandoptGroup)
def plot():
    """Draw figures: a hand on an object, energy maps, wrench hulls, rankings, Pareto fronts.

    \b
    Needs matplotlib (pip install 'handopt[plot]'). Examples:
      handopt plot design --design '{"topology": "RRP", "palm": 0.08, "d": [0.05, 0.04, 0.03], "phi": [0, 0, 0]}' \\
          --object T3 --pose 0 0.06 0 -o hand.png
      handopt plot ranking results.parquet -o ranking.svg
    """


for _command in (design, energy, wrench, ranking, pareto, trajectories, endpoints, plan_):
    plot.add_command(_command)

__all__ = ["plot"]
