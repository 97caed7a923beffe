"""Figures of hands, energy maps, wrench hulls and rankings (``handopt plot``).

Matplotlib's object-oriented API only: every figure is a :class:`~matplotlib.figure.Figure`
with its own Agg canvas, so nothing here touches pyplot's global state or the backend and
it works headless and in threads. Plots are drawn in millimetres and millijoules; the
library's quantities stay SI. Importing this module needs matplotlib (``handopt[plot]``).
"""
from __future__ import annotations

from handopt.plot.design import (
           SerialCase,
           any_design_figure,
           design_figure,
           fractal_design_figure,
           parse_command,
           serial_case,
)
from handopt.plot.fields import energy_data, energy_figure, wrench_data, wrench_figure
from handopt.plot.figure import DEFAULT_DPI, DEFAULT_SIZE, PlotError, new_figure, save
from handopt.plot.results import pareto_figure, ranking_figure

__all__ = ["DEFAULT_SIZE", "DEFAULT_DPI", "PlotError", "SerialCase", "serial_case", "parse_command",
           "new_figure", "save", "design_figure", "any_design_figure", "fractal_design_figure", "energy_data",
           "energy_figure", "wrench_data", "wrench_figure", "ranking_figure", "pareto_figure"]
