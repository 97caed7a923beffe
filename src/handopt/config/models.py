"""The validated config's data model: frozen pydantic models, all quantities SI.

:mod:`handopt.config.reader` builds them from YAML; ``Config.hash()`` and
``Config.model_settings()`` are what the sweep's manifest and the design ids use
(docs/model.md §1, §8).
"""
from __future__ import annotations

import hashlib
import json
import math
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, model_validator

__all__ = [
    "ConfigError", "Config", "ParamSpec", "ObjectRef", "Box", "Resolution", "Constants",
    "SerialFamily", "FractalFamily", "Families", "SERIAL_TOPOLOGIES", "DEG", "MAX_COUNT",
]

SERIAL_TOPOLOGIES = ("R", "P", "RR", "RP", "PR", "PP", "RRR", "RRP", "RPR", "RPP",
                     "PRR", "PRP", "PPR", "PPP")
DEG = math.pi / 180.0
MAX_COUNT = 10_000_000


class ConfigError(ValueError):
    """Invalid config; ``str()`` is one line ``file:line: key: expected ..., got ...``."""

    def __init__(self, message: str):
        # A newline inside a file name or foreign message must not break the one-line rule.
        super().__init__(" ".join(str(message).split()))


# --------------------------------------------------------------------------- models
class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ParamSpec(_Frozen):
    """Sample space of one design parameter (SI).

    ``kind`` is ``"values"`` or ``"linspace"`` (discrete, listed in ``values``) or
    ``"range"`` (continuous ``[lo, hi)``, only with the Sobol sampler; ``values`` empty).
    """

    kind: Literal["values", "linspace", "range"]
    values: tuple[float, ...] = ()
    lo: float
    hi: float

    @model_validator(mode="after")
    def _consistent(self):
        if self.kind == "range":
            if self.values or not self.lo < self.hi:
                raise ValueError("a range has no values and needs lo < hi")
        elif not self.values or self.lo != min(self.values) or self.hi != max(self.values):
            raise ValueError("discrete specs need values with lo = min and hi = max")
        return self

    def discrete(self) -> tuple[float, ...]:
        """The discrete values; raises ValueError for a continuous range."""
        if self.kind == "range":
            raise ValueError("a range has no discrete values; use sample()")
        return self.values

    def sample(self, u: float) -> float:
        """Map ``u`` in [0, 1) to a value: ``lo + u (hi - lo)`` or ``values[floor(u n)]``."""
        if not 0.0 <= u < 1.0:
            raise ValueError(f"u must be in [0, 1), got {u!r}")
        if self.kind == "range":
            return self.lo + u * (self.hi - self.lo)
        return self.values[min(int(u * len(self.values)), len(self.values) - 1)]


def _vals(*xs: float) -> ParamSpec:
    return ParamSpec(kind="values", values=tuple(xs), lo=min(xs), hi=max(xs))


def _rng(lo: float, hi: float) -> ParamSpec:
    return ParamSpec(kind="range", lo=lo, hi=hi)


class ObjectRef(_Frozen):
    """A test object: built-in id (``path`` None) or a user file (absolute ``path``).

    ``content`` holds a file object's canonical data (its ``to_dict()``, or its SHA-256)
    so that editing the file changes the config hash.
    """

    key: str
    path: Optional[str] = None
    content: Optional[dict] = None


class Box(_Frozen):
    x: tuple[float, float]
    y: tuple[float, float]


class Resolution(_Frozen):
    joint_samples: int = 12
    pose_step: float = 0.01
    angle_step: float = 15 * DEG
    pose_box: Box = Box(x=(-0.12, 0.12), y=(-0.02, 0.22))
    test_box: Box = Box(x=(-0.08, 0.08), y=(0.0, 0.16))
    commands: int = 256
    symmetric_fraction: float = 0.25
    boundary_iterations: int = 30
    fractal_angle_step: float = 15 * DEG
    fractal_offsets: tuple[float, ...] = (-0.01, 0.0, 0.01)
    wrench_sets: Literal["all", "cageable"] = "all"
    manipulation: bool = True


class Constants(_Frozen):
    r_link: float = 0.005
    stroke: float = 0.04
    theta_min: float = -90 * DEG
    theta_max: float = 90 * DEG
    torque: float = 0.1
    force: float = 2.0
    transmission: float = 1.0
    eps_cage: float = 1e-3
    eps_move: float = 1e-6


class SerialFamily(_Frozen):
    topologies: tuple[str, ...] = SERIAL_TOPOLOGIES
    sampler: Literal["sobol", "grid"] = "sobol"
    count: Optional[int] = None
    allocation: Literal["proportional", "equal"] = "proportional"
    palm: ParamSpec = _vals(0.08)
    d: ParamSpec = _rng(0.02, 0.06)
    phi: ParamSpec = _rng(-90 * DEG, 90 * DEG)
    d_1: Optional[ParamSpec] = None
    d_2: Optional[ParamSpec] = None
    d_3: Optional[ParamSpec] = None
    phi_1: Optional[ParamSpec] = None
    phi_2: Optional[ParamSpec] = None
    phi_3: Optional[ParamSpec] = None

    def space_for(self, joint_index: int) -> tuple[ParamSpec, ParamSpec]:
        """``(d, phi)`` sample spaces of joint ``joint_index`` (0-based), overrides applied."""
        if not 0 <= joint_index < 3:
            raise IndexError(f"joint_index must be 0, 1 or 2, got {joint_index!r}")
        j = joint_index + 1
        return (getattr(self, f"d_{j}") or self.d, getattr(self, f"phi_{j}") or self.phi)

    def design_count(self) -> int:
        """Designs the family samples, before duplicates are dropped: per topology the
        product of its value counts (grid) or its share of ``count`` (sobol), times the
        palm widths when they are discrete values."""
        palms = 1 if self.palm.kind == "range" else len(self.palm.values)
        if self.sampler == "sobol":
            return (self.count or 0) * palms
        return palms * sum(math.prod(len(s.values) for j in range(len(t)) for s in self.space_for(j))
                           for t in self.topologies)


class FractalFamily(_Frozen):
    sampler: Literal["grid", "sobol"] = "grid"
    count: Optional[int] = None
    n: ParamSpec = _vals(1, 2, 3, 4)
    d_w: ParamSpec = _vals(0.04)
    d_p: ParamSpec = _vals(0.02)
    level_scale: ParamSpec = _vals(0.5)
    r: ParamSpec = _vals(0.01)
    rho: ParamSpec = _vals(0.02)
    k_s: ParamSpec = _vals(1e-3)
    k_c: ParamSpec = _vals(1e6)
    F_a: ParamSpec = _vals(10.0)
    theta_lim: ParamSpec = _vals(60 * DEG)
    opening_max: float = 0.3
    contact: Literal["hertz", "linear"] = "hertz"

    def design_count(self) -> int:
        """Designs the family samples: ``count`` (sobol) or the product of the value counts."""
        if self.sampler == "sobol":
            return self.count or 0
        return math.prod(len(v.values) for v in dict(self).values() if isinstance(v, ParamSpec))


class Families(_Frozen):
    """The family blocks of a config. A YAML config may name the built-in families only
    (the reader checks); a config built in Python may carry a block for any registered
    family under its name (``Families(toy=...)``)."""

    model_config = ConfigDict(extra="allow", frozen=True)

    serial: Optional[SerialFamily] = None
    fractal: Optional[FractalFamily] = None


_DEFAULT_OBJECTS = tuple(ObjectRef(key=f"T{i}") for i in range(1, 11))


class Config(_Frozen):
    """A validated sweep config, all quantities SI."""

    name: str = ""
    seed: int = 0
    objects: tuple[ObjectRef, ...] = _DEFAULT_OBJECTS
    resolution: Resolution = Resolution()
    constants: Constants = Constants()
    families: Families

    def canonical(self) -> dict:
        """Plain JSON-able dict of the normalised config (absolute object paths left out,
        so moving a project directory keeps the hash; file contents are in)."""
        out = _canon(self.model_dump(exclude={"objects": {"__all__": {"path"}}}))
        # at their defaults, wrench_sets and manipulation stay out: the hash of a config
        # without them is kept
        for key in ("wrench_sets", "manipulation"):
            if getattr(self.resolution, key) == Resolution.model_fields[key].default:
                del out["resolution"][key]
        return out

    def hash(self) -> str:
        """SHA-256 hex of the canonical JSON."""
        return hashlib.sha256(_json(self.canonical()).encode()).hexdigest()

    def model_settings(self) -> dict:
        """The model-affecting part (resolution, constants) that enters design ids."""
        constants = _canon(self.constants.model_dump())
        # eps_move shapes only the manipulation graph (§11): at its default it stays out,
        # so the ids (and the command samples they seed) equal those of a config without it
        if self.constants.eps_move == Constants.model_fields["eps_move"].default:
            del constants["eps_move"]
        resolution = _canon(self.resolution.model_dump())
        # wrench_sets and manipulation choose which metrics are computed, not the model:
        # the ids (and the command samples they seed) are the same either way
        del resolution["wrench_sets"], resolution["manipulation"]
        return {"resolution": resolution, "constants": constants}


def _canon(obj):
    # 12 significant digits: '70 mm' (70 * 1e-3 = 0.07000000000000001) and 0.07 must hash
    # alike, while no value a config can express is conflated with a different one.
    if isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return obj
    if isinstance(obj, float):
        return float(f"{obj:.12g}") + 0.0  # + 0.0 turns -0.0 into 0.0
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy arrays and scalars from a shape's to_dict()
        return _canon(obj.tolist())
    return str(obj)


def _json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
