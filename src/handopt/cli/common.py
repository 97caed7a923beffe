"""What the commands share: exit codes, one-line errors, loading configs and results, output.

Exit codes: 0 success; 1 some evaluations failed (recorded as rows); 2 bad config, bad
usage or an unusable output; 130 interrupted by Ctrl-C; 143 terminated by SIGTERM.
"""
from __future__ import annotations

import json
import math
import sys

import click

from handopt.sweep.cores import usable_cores

__all__ = ["EXIT_ERRORS", "EXIT_USAGE", "EXIT_SIGINT", "EXIT_SIGTERM", "fail", "load_config", "read_results",
           "emit", "json_default", "finite", "parse_json", "load_families", "usable_cores", "HandoptGroup",
           "MAX_SEED", "MAX_ROWS", "MAX_PIXELS", "MAX_JOBS"]

EXIT_ERRORS, EXIT_USAGE, EXIT_SIGINT, EXIT_SIGTERM = 1, 2, 130, 143

#: Bounds of the numeric options: a config's seed (0 to 2**63 - 1), a design count (a
#: config has at most 10,000,000 designs: ``handopt.config.models.MAX_COUNT``, not
#: imported to keep the command line light), a raster's width and height in pixels and
#: the local worker processes of a sweep.
MAX_SEED = 2**63 - 1
MAX_ROWS = 10_000_000
MAX_PIXELS = 20_000
MAX_JOBS = 1024


class _OneLineUsageError(click.UsageError):
    """A click usage error shown as ``handopt: error: <message> (see <command> --help)``."""

    def __init__(self, message: str, ctx=None, where: str | None = None):
        super().__init__(message, ctx)
        self.where = where or (ctx.command_path if ctx is not None else "handopt")

    def show(self, file=None):
        msg = " ".join(self.format_message().split())
        click.echo(f"handopt: error: {msg} (see {self.where} --help)", err=True)


#: click >= 8.2 raises this for a bare group, to print its help (8.1 exits instead)
_NO_ARGS_IS_HELP = getattr(click.exceptions, "NoArgsIsHelpError", ())


def _one_line(exc: click.UsageError, where: str | None = None) -> click.UsageError:
    if isinstance(exc, (_OneLineUsageError, _NO_ARGS_IS_HELP)):
        return exc  # already restyled, or the help a bare group prints
    out = _OneLineUsageError(exc.format_message(), exc.ctx, None if exc.ctx is not None else where)
    out.exit_code = exc.exit_code
    return out


class HandoptGroup(click.Group):
    """A group whose usage errors (a bad option value, an unknown option or command, a
    missing argument), its own and its subcommands', are one line in handopt's style,
    exit 2: ``handopt: error: <message> (see handopt <command> --help)``. A bare group
    (``handopt``, ``handopt plot``) still prints its help."""

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except click.UsageError as exc:
            where = f"{parent.command_path} {info_name}" if parent is not None else info_name
            raise _one_line(exc, where) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except click.UsageError as exc:
            # click's parser raises some errors without a context: name the subcommand
            sub = ctx.invoked_subcommand
            raise _one_line(exc, f"{ctx.command_path} {sub}" if sub else ctx.command_path) from None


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
    from handopt.sweep.results import ResultsError
    from handopt.sweep.results import read_results as read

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
