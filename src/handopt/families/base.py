"""What every hand family shares: the :class:`Design` record, its id, its result row, and
the :class:`Family` base that a family package implements (docs/model.md §1, §8).

The sweep, ranking, inspection and plotting code see a family only through this
interface (:mod:`handopt.families.registry` holds the registered ones), so a new family
is a new package here and one ``register`` call.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import ClassVar

__all__ = ["Design", "Family", "design_id", "result_row", "COMMON_COLUMNS", "ROW_TAIL", "canonical_float", "InputError",
           "design_record", "PluginError"]

#: Result columns every row has before the family's parameters ...
COMMON_COLUMNS = ("design_id", "family", "topology")
#: ... and after them: the object, then the family's metrics, then these.
ROW_TAIL = ("valid", "error", "eval_seconds")


class PluginError(ImportError):
    """A module named in ``HANDOPT_PLUGINS`` cannot be imported (the message is one line)."""


class InputError(ValueError):
    """Bad user input to a family (a design or command given on the command line); the
    message is one line and names the option."""


@dataclass(frozen=True)
class Design:
    """One sampled design: family, topology and its parameters (SI), with a stable id."""

    design_id: str
    family: str
    topology: str
    params: dict = field(hash=False)


def canonical_float(v) -> float:
    """A parameter value as design ids hash it: rounded to 1e-6, no negative zero."""
    return round(float(v), 6) + 0.0  # + 0.0 turns -0.0 into 0.0


def design_id(family: str, topology: str, params: dict, model_settings: dict) -> str:
    """First 16 hex digits of SHA-256 over the canonical JSON of the design (§1).

    >>> design_id("serial", "R", {"palm": 0.08, "d_1": 0.04, "phi_1": 0.0}, {})
    '8c3e2e86f8314169'
    """
    payload = {"family": family, "topology": topology,
               "params": {k: canonical_float(v) for k, v in sorted(params.items())},
               "model": model_settings}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class Family:
    """A hand family: what the sweep, ``rank``, ``inspect`` and ``plot`` need of it.

    Subclasses set the class attributes and implement the methods that raise
    ``NotImplementedError``; the others have defaults that suit a family whose designs are
    evaluated one at a time.

    Attributes
    ----------
    name : str
        The family's key in configs, results (``family`` column) and ``--family``.
    revision : int
        Model revision, kept in a results manifest so a resume never mixes two models.
        Raise it when the same config gives different scores.
    param_columns : tuple of str
        Result columns of the design parameters, in order (SI floats).
    integer_columns : frozenset of str
        Those of ``param_columns`` that hold integers (stored as int64).
    metrics : tuple of str
        Per (design, object) metric columns (float64), in order.
    default_metric : str
        What ``rank`` sorts by when no ``--metric`` is given (may be a per-design column
        that :meth:`aggregate` adds, as the serial family's ``H``).
    summary_metrics : tuple of str
        The metrics a ranking figure shows when none is asked for.
    topology_order : tuple of str
        Topologies in display order; empty when the topology is a numeric level drawn
        over ``level_column``.
    level_column : str
        A numeric parameter that orders this family's designs in figures (``""``: none).
    energy_maps : bool
        Whether ``plot energy`` / ``plot wrench`` apply (the family has energy fields).
    optional_metrics : dict
        Metric → the config setting that leaves it out (NaN), for ``rank``'s message.
    """

    name: ClassVar[str] = ""
    revision: ClassVar[int] = 1
    param_columns: ClassVar[tuple] = ()
    integer_columns: ClassVar[frozenset] = frozenset()
    metrics: ClassVar[tuple] = ()
    default_metric: ClassVar[str] = ""
    summary_metrics: ClassVar[tuple] = ()
    topology_order: ClassVar[tuple] = ()
    level_column: ClassVar[str] = ""
    energy_maps: ClassVar[bool] = False
    optional_metrics: ClassVar[dict] = {}

    # -- configs and designs -----------------------------------------------------------
    def config_of(self, cfg):
        """This family's block of a validated config, or None when the config has none."""
        return getattr(cfg.families, self.name, None)

    def sample(self, cfg, block) -> list[Design]:
        """Every design the config's family ``block`` samples, in a deterministic order."""
        raise NotImplementedError

    def owns_topology(self, topology: str) -> bool:
        """Whether ``topology`` names one of this family's topologies (for design lists
        without a family column)."""
        return topology in self.topology_order

    def claims(self, raw: dict) -> bool:
        """Whether an inspect ``--design`` JSON without a ``family`` key is this
        family's (by a key only it has); the first registered family takes the rest."""
        return False

    def parse_design(self, raw: dict, cfg) -> Design:
        """A design from ``handopt inspect --design`` JSON (already a dict), with the
        config's resolution and constants in its id. Raises ValueError (one line)."""
        raise NotImplementedError

    def refine_space(self, cfg, design: Design) -> dict:
        """The continuous parameters ``handopt refine`` may move for ``design``, each
        with its bounds ``(lo, hi)`` (SI) from the config's sample space; parameters
        that fix the design's structure (a topology, a depth) are left out. Default:
        none."""
        return {}

    def with_params(self, cfg, design: Design, params: dict) -> Design:
        """``design`` with ``params`` (some of its parameters, SI) changed: a new design
        with its own id under ``cfg``'s model settings."""
        raise NotImplementedError

    def coarsen_resolution(self, res, s: float, first: bool):
        """``res`` coarsened by the factor ``s`` > 1 in the fields this family's scores
        depend on, for a screening level of ``handopt optimize`` (``first``: its coarsest
        level). Default: nothing to coarsen (every level is the config's resolution)."""
        return res

    def describe_resolution(self, res) -> str:
        """The fields of a config's ``resolution`` this family's scores depend on, in a
        few words (``handopt optimize`` logs each level's)."""
        return repr(res)

    # -- evaluation --------------------------------------------------------------------
    def settings(self, cfg):
        """What a worker needs besides the designs and the objects (small, picklable)."""
        raise NotImplementedError

    def task_key(self, design: Design):
        """Designs of one family with equal keys form one sweep task (they may share
        work); the default puts every design in a task of its own."""
        return design.design_id

    #: Whether a task's objects may run as separate tasks (nothing is shared across the
    #: objects), which balances the workers at the end of a sweep with few designs.
    splittable: ClassVar[bool] = True

    def memory_bytes(self, cfg, objects: dict) -> tuple[float, str]:
        """Peak bytes one worker needs for this family's largest evaluation beyond an
        idle worker's, and what that evaluation is (for the error that refuses it)."""
        return 0.0, ""

    def warnings(self, cfg, objects: dict) -> list[str]:
        """One-line warnings about a config this family cannot score well."""
        return []

    def kernels_cached(self) -> bool:
        """Whether the family's compiled kernels are in numba's cache (default: it has
        none). When not, a sweep announces the compile and runs :meth:`warm_up` first."""
        return True

    def warm_up(self, cfg, objects: dict) -> None:
        """Compile the family's kernels in this process (a tiny evaluation), so that a
        sweep's workers load them from the cache instead of each compiling them."""

    def head_starts(self) -> tuple:
        """Compiles that other processes may run while :meth:`warm_up` runs (default:
        none): picklable functions of no arguments, each compiling by signature
        some of the kernels the warm-up reaches late, most useful first. They only save
        time: the warm-up alone must compile everything."""
        return ()

    def pair_cost(self, design: Design, n_orientations: float, group_size: int) -> float:
        """Relative cost of one (design, object) pair in the sweep's cost units
        (:mod:`handopt.sweep.cost`); ``group_size`` designs share the task."""
        return max(1.0, n_orientations)

    def evaluate(self, designs: list[Design], shape, settings) -> list[dict]:
        """Metrics of each design of one task on one object: per design a dict of the
        family's ``metrics`` plus ``valid`` (bool) and optionally ``eval_seconds``.
        Raising is allowed: the sweep then evaluates the designs one at a time and
        records the error against the pair that raised."""
        raise NotImplementedError

    def prepare(self, designs: list[Design], settings):
        """Object-independent work of a task, done once and passed to :meth:`evaluate`
        as ``settings``' companion (default: nothing)."""
        return None

    def inspect(self, design: Design, shape, pose, command: str | None, cfg) -> dict:
        """Everything the model says about one design, object, pose (and command)."""
        raise NotImplementedError

    # -- results -----------------------------------------------------------------------
    def aggregate(self, rows, designs):
        """Per-design columns beyond the means of ``metrics`` (``rows``: this family's
        result rows; ``designs``: their per-design means, indexed by design). Returns
        ``designs``, with columns added or renamed."""
        return designs

    def design_columns(self) -> tuple:
        """Per-design columns :meth:`aggregate` gives, besides the parameters."""
        return self.metrics

    def __repr__(self) -> str:
        return f"<family {self.name} r{self.revision}>"


def design_record(design: Design, family: Family) -> dict:
    """The design's columns of a result row: id, family, topology, then the family's
    parameters (NaN where one does not apply, as ``d_3`` of a two-joint finger)."""
    row = {"design_id": design.design_id, "family": design.family, "topology": design.topology}
    for c in family.param_columns:
        v = design.params.get(c, math.nan)
        row[c] = int(v) if c in family.integer_columns else float(v)
    return row


def result_row(design: Design, family: Family, object_key: str, metrics: dict | None = None,
               valid: bool = False, error: str = "", seconds: float = math.nan) -> dict:
    """The one result row of (``design``, ``object_key``): its family's columns only.

    ``metrics`` maps metric names to values; a metric it lacks is NaN (a failed
    evaluation has none).
    """
    metrics = metrics or {}
    row = design_record(design, family)
    row["object"] = object_key
    for m in family.metrics:
        row[m] = float(metrics[m]) if m in metrics else math.nan
    row.update(valid=bool(valid), error=error, eval_seconds=float(seconds))
    return row
