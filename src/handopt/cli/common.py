"""What the commands share: exit codes, one-line errors, loading configs and results, output.

Exit codes: 0 success; 1 some evaluations failed (recorded as rows); 2 bad config, bad
usage or an unusable output; 130 interrupted by Ctrl-C; 143 terminated by SIGTERM.
"""
from __future__ import annotations

import json
import math
import sys

import click

__all__ = ["EXIT_ERRORS", "EXIT_USAGE", "EXIT_SIGINT", "EXIT_SIGTERM", "fail", "load_config", "read_results",
           "emit", "json_default", "finite", "parse_json", "load_families"]

EXIT_ERRORS, EXIT_USAGE, EXIT_SIGINT, EXIT_SIGTERM = 1, 2, 130, 143


def fail(msg: str, code: int = EXIT_USAGE):
    click.echo(f"handopt: error: {msg}", err=True)
    sys.exit(code)


def load_config(path):
    from handopt.config import ConfigError, load_config

    try:
        return load_config(path)
    except ConfigError as exc:
        fail(str(exc))


def json_default(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)


def finite(x):
    """JSON has no infinity: unbounded values are printed as null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    return x


def emit(df, fmt: str, floatfmt: str = "{:.4g}"):
    if fmt == "csv":
        click.echo(df.to_csv(index=False), nl=False)
    elif fmt == "json":
        click.echo(df.to_json(orient="records", indent=1, double_precision=15))
    else:
        if df.empty:
            click.echo("(no rows)")
            return
        click.echo(df.to_string(index=False, float_format=lambda v: floatfmt.format(v)))


def read_results(path):
    """The rows of a results dataset, or a one-line exit 2 (unreadable, or no rows yet)."""
    from handopt.sweep.store import ResultsError
    from handopt.sweep.store import read_results as read

    try:
        df = read(path)
    except ResultsError as exc:
        fail(str(exc))
    except (OSError, ValueError) as exc:
        fail(f"{path}: cannot read results: {exc}")
    if df.empty:
        fail(f"{path}: no results yet")
    return df




def parse_json(text, what):
    try:
        return json.loads(text)
    except ValueError as exc:
        fail(f"--{what}: not valid JSON ({exc})")


def load_families() -> dict:
    """The registered families (:data:`handopt.families.registry.FAMILIES`), or exit 2
    with one line when a plugin of ``HANDOPT_PLUGINS`` cannot be imported."""
    from handopt.families.base import PluginError

    try:
        from handopt.families.registry import FAMILIES
    except PluginError as exc:
        fail(str(exc))
    return FAMILIES
