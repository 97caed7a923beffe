"""The figures' common ground: size, colours, a pyplot-free figure and its file format."""
from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["DEFAULT_SIZE", "DEFAULT_DPI", "PlotError", "new_figure", "save"]

#: Figure size (inches) and resolution: 800 × 600 px PNGs unless asked otherwise.
DEFAULT_SIZE = (8.0, 6.0)
DEFAULT_DPI = 100
MM = 1e3
#: One colour per finger joint count (1, 2, 3), shared by the ranking and Pareto plots.
JOINT_COLOURS = {1: "#1b9e77", 2: "#d95f02", 3: "#7570b3"}
_HAND, _OBJ = "#4d4d4d", "#f2c14e"


class PlotError(ValueError):
    """Bad plot input; the message is one line."""


def new_figure(size=None) -> Figure:
    """A figure with its own Agg canvas (no pyplot) and constrained layout."""
    fig = Figure(figsize=tuple(size or DEFAULT_SIZE), dpi=DEFAULT_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path, dpi: float | None = None) -> str:
    """Write ``fig`` as SVG when ``path`` ends in ``.svg``, else as PNG; returns the format."""
    fmt = "svg" if str(path).lower().endswith(".svg") else "png"
    # No bbox_inches="tight": the pixel size must be the requested one.
    fig.savefig(path, format=fmt, dpi=dpi or DEFAULT_DPI)
    return fmt
