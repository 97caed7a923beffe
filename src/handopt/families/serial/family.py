"""The serial (Model W) family as the registry sees it (docs/model.md §3–6)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handopt.config.models import SERIAL_TOPOLOGIES, Constants, Resolution
from handopt.families.base import Design, Family, design_id
from handopt.families.sampling import allocate, space_points
from handopt.families.serial.cost import serial_pair_cost
from handopt.families.serial.design import design_from_params
from handopt.families.serial.metrics import MANIPULATION_METRICS, METRICS

__all__ = ["SerialFamily", "SerialSettings", "PARAM_COLUMNS", "COARSE_BOUNDARY_ITERATIONS"]

PARAM_COLUMNS = ("palm", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3")


@dataclass(frozen=True)
class SerialSettings:
    """What a worker needs to evaluate serial designs: the config's own models."""

    resolution: Resolution
    constants: Constants
    seed: int


#: ``boundary_iterations`` of ``handopt optimize``'s first level: the serial kernels'
#: bisection steps alone (``ISOLATION_STEPS`` of :mod:`handopt.families.serial.kernels.boundary`),
#: so boundary points lie within 1/32 of a joint cell on the free side and no exact
#: clearance is computed (about 40 % of that level's time). A copy, so that importing the
#: family does not import numba; tests/test_optimize.py checks that the two agree.
COARSE_BOUNDARY_ITERATIONS = 5


class SerialFamily(Family):
    """Two mirrored fingers of 1–3 R/P joints on a palm, scored by manipulability."""

    name = "serial"
    revision = 3
    param_columns = PARAM_COLUMNS
    metrics = METRICS + MANIPULATION_METRICS
    default_metric = "H"
    summary_metrics = ("H",)
    topology_order = SERIAL_TOPOLOGIES
    energy_maps = True
    optional_metrics = {"manipulability_free": "resolution.wrench_sets: cageable",
                        **dict.fromkeys(MANIPULATION_METRICS, "resolution.manipulation: false")}

    def sample(self, cfg, block) -> list[Design]:
        model = cfg.model_settings()
        model["family"] = self.name
        topos = list(block.topologies)
        palm_discrete = block.palm.kind != "range"
        dims = [2 * len(t) + (0 if palm_discrete else 1) for t in topos]
        counts = allocate(block.count, dims, block.allocation) if block.sampler == "sobol" else [None] * len(topos)
        out = []
        for topo, count in zip(topos, counts):
            if count == 0:
                continue
            specs, names = [], []
            for j in range(len(topo)):
                specs += list(block.space_for(j))
                names += [f"d_{j + 1}", f"phi_{j + 1}"]
            if not palm_discrete:
                specs.append(block.palm)
                names.append("palm")
            points = space_points(specs, block.sampler, count, f"{cfg.seed}:serial:{topo}")
            for palm in (block.palm.discrete() if palm_discrete else [None]):
                for p in points:
                    params = dict(zip(names, p))
                    if palm is not None:
                        params["palm"] = palm
                    out.append(Design(design_id(self.name, topo, params, model), self.name, topo, params))
        return out

    def parse_design(self, raw: dict, cfg) -> Design:
        from handopt.families.serial.inspection import parse_serial_design

        return parse_serial_design(raw, cfg)

    def refine_space(self, cfg, design: Design) -> dict:
        """palm, d_j and φ_j of the design's joints, each over its sample space's
        [lo, hi] (a discrete space's smallest and largest value)."""
        block = self.config_of(cfg)
        if block is None:
            return {}
        out = {"palm": (block.palm.lo, block.palm.hi)}
        for j in range(len(design.topology)):
            d, phi = block.space_for(j)
            out[f"d_{j + 1}"] = (d.lo, d.hi)
            out[f"phi_{j + 1}"] = (phi.lo, phi.hi)
        return {k: v for k, v in out.items() if v[0] < v[1]}

    def with_params(self, cfg, design: Design, params: dict) -> Design:
        new = {**design.params, **{k: float(v) for k, v in params.items()}}
        design_from_params(design.topology, new)  # validates
        model = cfg.model_settings()
        model["family"] = self.name
        return Design(design_id(self.name, design.topology, new, model), self.name, design.topology, new)

    def coarsen_resolution(self, res, s: float, first: bool):
        """Joint samples ÷ s (at least 3), pose and angle steps × s, no manipulation graph.

        The pose and test boxes stay, so every level scores the same region; the pose step
        stays within the test box's margin inside the pose box (as a config's must), so no
        test pose lies on the escape border. The command sample stays the config's: it
        decides which test poses are cageable, a smaller one misses caging commands
        unevenly across designs, and the caging floods are cheap beside the wrench sets.
        H does not need the graph (``manipulation: false``). The first level computes the
        wrench sets only where they count for H (``wrench_sets: cageable``; its
        ``manipulability_free`` is NaN): most of its designs are cageable at few test
        poses, while the later levels' shortlists, the best designs, are cageable at many,
        where that mode costs more than it saves. It also locates the sub-cell boundary
        points by bisection alone (:data:`COARSE_BOUNDARY_ITERATIONS`: within 1/32 of a
        joint cell, on the free side, up to ~2 mJ of energy at the default constants), a
        screen's accuracy; the later levels refine them as the config says (on level 1's
        cells 1/32 is more energy than the 1 mJ cage depth, enough to reorder the designs
        the last level chooses from).
        """
        margin = min(min(t[0] - p[0], p[1] - t[1]) for p, t in ((res.pose_box.x, res.test_box.x),
                                                                (res.pose_box.y, res.test_box.y)))
        return res.model_copy(update=dict(
            joint_samples=max(3, int(round(res.joint_samples / s))),
            pose_step=max(res.pose_step, min(res.pose_step * s, margin)), angle_step=res.angle_step * s,
            boundary_iterations=(min(res.boundary_iterations, COARSE_BOUNDARY_ITERATIONS) if first
                                 else res.boundary_iterations),
            wrench_sets="cageable" if first else res.wrench_sets, manipulation=False))

    def describe_resolution(self, res) -> str:
        return (f"{res.joint_samples} joint samples, {res.pose_step * 1e3:.3g} mm, "
                f"{math.degrees(res.angle_step):.3g} deg, {res.commands} commands")

    def settings(self, cfg) -> SerialSettings:
        return SerialSettings(cfg.resolution, cfg.constants, int(cfg.seed))

    def task_key(self, design: Design):
        # designs differing only in palm width share their finger tables (tables.py)
        return (design.topology,) + tuple((n, round(v, 12)) for n, v in sorted(design.params.items())
                                          if n != "palm")

    splittable = False  # a task's objects share its finger models and commands

    def memory_bytes(self, cfg, objects: dict) -> tuple[float, str]:
        from handopt.families.serial.resources import memory_bytes

        return memory_bytes(cfg, objects)

    def warnings(self, cfg, objects: dict) -> list[str]:
        from handopt.families.serial.grids import coverage_warnings

        return coverage_warnings(cfg.resolution)

    def kernels_cached(self) -> bool:
        import importlib

        from handopt.jit import kernels_cached

        names = ("assemble", "boundary", "caging", "collide", "ellipses", "freeset", "geometry", "gradients",
                 "gridgraph", "hull", "minkowski", "motion", "palm_lanes", "polytope", "scoring", "segments",
                 "sources", "witness")
        return kernels_cached([importlib.import_module(f"handopt.families.serial.kernels.{n}") for n in names])

    def warm_up(self, cfg, objects: dict) -> None:
        from handopt.config.models import Box
        from handopt.families.serial.design import SerialDesign
        from handopt.families.serial.evaluate import evaluate_serial_group

        # every kernel at every argument type a sweep uses: R and P joints, a group of
        # palms (the shared tables), and the config's objects (circles, polygons, ellipses)
        res = cfg.resolution.model_copy(update=dict(
            joint_samples=3, pose_step=0.04, commands=4, pose_box=Box(x=(-0.08, 0.08), y=(-0.02, 0.14)),
            test_box=Box(x=(-0.04, 0.04), y=(0.0, 0.1))))
        designs = [SerialDesign("RPR", p, (0.04, 0.03, 0.03), (0.1, 0.0, -0.2)) for p in (0.06, 0.08)]
        for key, shape in objects.items():
            evaluate_serial_group(designs, shape, res, cfg.constants, 0, ["a", "b"])
            evaluate_serial_group(designs[:1], shape, res, cfg.constants, 0, ["a"])

    def head_starts(self) -> tuple:
        from handopt.families.serial.head_starts import HEAD_STARTS

        return HEAD_STARTS

    def pair_cost(self, design: Design, n_orientations: float, group_size: int) -> float:
        return serial_pair_cost(design.topology, n_orientations, group_size)

    def prepare(self, designs: list[Design], settings: SerialSettings):
        from handopt.families.serial.evaluate import prepare_serial_group

        return prepare_serial_group([design_from_params(d.topology, d.params) for d in designs],
                                    settings.resolution, settings.constants, settings.seed,
                                    [d.design_id for d in designs])

    def evaluate(self, designs: list[Design], shape, settings: SerialSettings, prepared=None) -> list[dict]:
        from handopt.families.serial.evaluate import evaluate_serial_group

        return evaluate_serial_group([design_from_params(d.topology, d.params) for d in designs], shape,
                                     settings.resolution, settings.constants, settings.seed,
                                     [d.design_id for d in designs], prepared)

    def inspect(self, design: Design, shape, pose, command: str | None, cfg) -> dict:
        from handopt.families.serial.inspection import inspect_serial

        return inspect_serial(design, shape, pose, command, self.settings(cfg))

    def aggregate(self, rows, designs):
        """``H`` (the mean manipulability over objects, the study's objective) and
        ``H_norm`` (the mean of each object's manipulability over the best design's on
        that object in these results, docs/model.md §8)."""
        designs = designs.rename(columns={"manipulability": "H"})
        best = rows.groupby("object")["manipulability"].transform("max")
        norm = np.where(best > 0, rows["manipulability"] / best.where(best > 0, 1.0), 0.0)
        keys = [rows[k] for k in designs.index.names]
        designs["H_norm"] = type(rows["manipulability"])(norm, index=rows.index).groupby(keys).mean()
        return designs

    def design_columns(self) -> tuple:
        return ("H",) + self.metrics[1:] + ("H_norm",)
