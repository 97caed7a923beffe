"""The registered hand families: the one place the rest of handopt looks a family up.

>>> from handopt.families.registry import FAMILIES, get
>>> list(FAMILIES)
['serial', 'fractal']
>>> get("serial").default_metric
'H'
"""
from __future__ import annotations

import importlib
import os

from handopt.families.base import Family, PluginError
from handopt.families.fractal.family import FractalFamily
from handopt.families.serial.family import SerialFamily

__all__ = ["FAMILIES", "register", "unregister", "get", "in_config", "revisions", "family_of_topology",
           "UnknownFamily", "PluginError", "PLUGINS_ENV"]

#: Environment variable naming plugin modules (comma-separated) that the registry imports
#: once the built-in families are registered, in every process that loads it: the
#: command line's and every worker's, local or on a Dask cluster (they inherit it).
PLUGINS_ENV = "HANDOPT_PLUGINS"

#: name → :class:`~handopt.families.base.Family`, in registration order (which orders
#: result columns, rankings and figures).
FAMILIES: dict[str, Family] = {}


class UnknownFamily(KeyError):
    """A family name no family is registered under (the message is one line)."""

    def __str__(self) -> str:
        return self.args[0]


def register(family: Family) -> Family:
    """Add ``family`` under its ``name`` (replacing one of that name); returns it."""
    if not family.name:
        raise ValueError("a family needs a name")
    FAMILIES[family.name] = family
    return family


def unregister(name: str) -> None:
    """Remove the family ``name`` (tests that register a family of their own)."""
    FAMILIES.pop(name, None)


def get(name: str) -> Family:
    """The family registered as ``name``; raises :class:`UnknownFamily`."""
    try:
        return FAMILIES[name]
    except KeyError:
        raise UnknownFamily(f"unknown family {name!r} (have: {', '.join(FAMILIES)})") from None


def in_config(cfg) -> list[tuple[Family, object]]:
    """``(family, its config block)`` for every registered family ``cfg`` sweeps."""
    out = []
    for fam in FAMILIES.values():
        block = fam.config_of(cfg)
        if block is not None:
            out.append((fam, block))
    return out


def revisions(cfg) -> dict:
    """{family: model revision} of the families ``cfg`` sweeps."""
    return {fam.name: fam.revision for fam, _ in in_config(cfg)}


def family_of_topology(topology: str) -> str | None:
    """The family whose topology ``topology`` is (None if none claims it)."""
    for fam in FAMILIES.values():
        if fam.owns_topology(topology):
            return fam.name
    return None


def _load_plugins(names: str) -> None:
    """Import each plugin module of ``names`` (comma-separated); a plugin registers or
    adapts families through this module's functions."""
    for name in (n.strip() for n in names.split(",")):
        if not name:
            continue
        try:
            importlib.import_module(name)
        except Exception as exc:
            raise PluginError(f"{PLUGINS_ENV}: cannot import plugin {name!r} "
                              f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None


register(SerialFamily())
register(FractalFamily())
_load_plugins(os.environ.get(PLUGINS_ENV, ""))
