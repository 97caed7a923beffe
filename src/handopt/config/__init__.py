"""Sweep configs: read YAML, validate every value, normalise to SI (docs/model.md §1, §4–§8).

``load_config(path)`` returns a frozen :class:`Config`. Every problem with the input --
malformed YAML, unsafe tags, unknown keys, wrong types, impossible values, missing object
files -- raises :class:`ConfigError` whose ``str()`` is one line,
``"<file>:<line>: <dotted.key>: expected <...>, got <...>"``, so that a user (or CI log)
sees where to look without a traceback.

Validation is done by an explicit walk over the parsed YAML rather than by pydantic's own
coercion: the walk knows each key's line, its unit kind and its bounds, which gives better
messages than pydantic's generic ones. The pydantic models then hold the result (frozen,
``extra="forbid"``); a ValidationError from them is still converted, as a safety net.
"""
from __future__ import annotations

from handopt.config.models import (
                                    SERIAL_TOPOLOGIES,
                                    Box,
                                    Config,
                                    ConfigError,
                                    Constants,
                                    Families,
                                    FractalFamily,
                                    ObjectRef,
                                    ParamSpec,
                                    Resolution,
                                    SerialFamily,
)
from handopt.config.reader import load_config, load_config_text, read_fractal_design, read_serial_params

__all__ = [
    "ConfigError", "Config", "ParamSpec", "ObjectRef", "Box", "Resolution", "Constants",
    "SerialFamily", "FractalFamily", "Families", "SERIAL_TOPOLOGIES",
    "load_config", "load_config_text", "read_fractal_design", "read_serial_params",
]
