"""The Fractal Hand family as the registry sees it (docs/model.md §7)."""
from __future__ import annotations

from dataclasses import dataclass

from handopt.families.base import Design, Family, canonical_float, design_id
from handopt.families.sampling import space_points
from handopt.families.serial.cost import UNIT_SECONDS

__all__ = ["FractalFamily", "FractalSettings", "PARAM_COLUMNS", "METRICS", "ORIENTATION_SECONDS"]

PARAM_COLUMNS = ("n", "d_w", "d_p", "level_scale", "r", "rho", "k_s", "k_c", "F_a", "theta_lim")
METRICS = ("stable_fraction", "mean_min_stiffness", "mean_contacts", "mean_displacement", "settled_fraction",
           "mean_preload")

#: Seconds per fractal pair and object orientation, by tree depth: the default design
#: over T1–T10 at the default test poses (three offsets per orientation), one process,
#: with the compiled solver: 0.062, 0.083, 0.39 and 1.24 s per pair over the objects' 104
#: orientations. Rough against the serial unit, the two having been timed in different
#: runs; other ``fractal_offsets`` or ``fractal_angle_step`` change every fractal pair
#: alike, which keeps their order among themselves but not their weight against serial
#: pairs.
ORIENTATION_SECONDS = {1: 0.0060, 2: 0.0080, 3: 0.038, 4: 0.119}
#: Deeper trees than measured: three times per level, as from depth 3 to 4.
DEEPER = 3.0


@dataclass(frozen=True)
class FractalSettings:
    """What a worker needs to evaluate fractal designs (SI)."""

    offsets: tuple = (-0.01, 0.0, 0.01)
    angle_step: float = 0.2617993877991494
    opening_max: float = 0.3
    contact: str = "hertz"


def spec_from_params(params: dict, settings: FractalSettings):
    """The :class:`~handopt.families.fractal.design.FractalSpec` of result-column
    parameters under ``settings``."""
    from handopt.families.fractal.design import FractalSpec

    return FractalSpec.from_params(
        n=int(params["n"]), d_w=params["d_w"], d_p=params["d_p"], level_scale=params["level_scale"],
        r=params["r"], rho=params["rho"], k_s=params["k_s"], k_c=params["k_c"], F_a=params["F_a"],
        theta_lim=params["theta_lim"], opening_max=settings.opening_max, contact=settings.contact)


def _depth_seconds(depth: int) -> float:
    top = max(ORIENTATION_SECONDS)
    if depth > top:
        return ORIENTATION_SECONDS[top] * DEEPER ** (depth - top)
    return ORIENTATION_SECONDS.get(max(depth, 1), ORIENTATION_SECONDS[1])


class FractalFamily(Family):
    """Two tree-shaped passive fingers on one closing actuator, scored by grasp stability."""

    name = "fractal"
    revision = 3
    param_columns = PARAM_COLUMNS
    integer_columns = frozenset({"n"})
    metrics = METRICS
    default_metric = "stable_fraction"
    summary_metrics = ("stable_fraction", "mean_min_stiffness", "mean_contacts")
    level_column = "n"

    def model_settings(self, cfg, block) -> dict:
        """What enters a fractal design's id besides its parameters."""
        model = cfg.model_settings()
        model.update(family=self.name, opening_max=canonical_float(block.opening_max), contact=block.contact)
        return model

    def sample(self, cfg, block) -> list[Design]:
        model = self.model_settings(cfg, block)
        names = list(PARAM_COLUMNS)
        out = []
        for p in space_points([getattr(block, n) for n in names], block.sampler, block.count, f"{cfg.seed}:fractal"):
            params = dict(zip(names, p))
            params["n"] = float(int(round(params["n"])))
            topo = f"n{int(params['n'])}"
            out.append(Design(design_id(self.name, topo, params, model), self.name, topo, params))
        return out

    def owns_topology(self, topology: str) -> bool:
        return topology[:1] == "n" and topology[1:].isdigit()

    def claims(self, raw: dict) -> bool:
        return "n" in raw

    def defaults(self, cfg):
        """The config's fractal block, or the defaults when it has none."""
        from handopt.config.models import FractalFamily as Block

        return self.config_of(cfg) or Block()

    def parse_design(self, raw: dict, cfg) -> Design:
        from handopt.config import read_fractal_design

        block = self.defaults(cfg)
        given = read_fractal_design(raw)  # ConfigError (a ValueError) names the key
        params = {c: given.get(c, float(getattr(block, c).discrete()[0])) for c in PARAM_COLUMNS}
        topo = f"n{int(params['n'])}"
        return Design(design_id(self.name, topo, params, self.model_settings(cfg, block)), self.name, topo, params)

    def refine_space(self, cfg, design: Design) -> dict:
        """Every parameter but the depth ``n``, over its sample space's [lo, hi]."""
        block = self.config_of(cfg)
        if block is None:
            return {}
        return {c: (getattr(block, c).lo, getattr(block, c).hi) for c in PARAM_COLUMNS
                if c != "n" and getattr(block, c).lo < getattr(block, c).hi}

    def with_params(self, cfg, design: Design, params: dict) -> Design:
        new = {**design.params, **{k: float(v) for k, v in params.items() if k != "n"}}
        model = self.model_settings(cfg, self.defaults(cfg))
        return Design(design_id(self.name, design.topology, new, model), self.name, design.topology, new)

    def coarsen_resolution(self, res, s: float, first: bool):
        """The test poses' angle step × s (the offsets stay)."""
        return res.model_copy(update=dict(fractal_angle_step=res.fractal_angle_step * s))

    def describe_resolution(self, res) -> str:
        import math

        offsets = ", ".join(f"{o * 1e3:.3g}" for o in res.fractal_offsets)
        return f"test poses every {math.degrees(res.fractal_angle_step):.3g} deg at offsets {offsets} mm"

    def settings(self, cfg) -> FractalSettings:
        r, block = cfg.resolution, self.defaults(cfg)
        return FractalSettings(tuple(r.fractal_offsets), float(r.fractal_angle_step), float(block.opening_max),
                               block.contact)

    def kernels_cached(self) -> bool:
        import importlib

        from handopt.jit import kernels_cached

        return kernels_cached([importlib.import_module(f"handopt.families.fractal.kernels.{n}")
                               for n in ("contacts", "distance", "grasp", "potential", "trust_region")])

    def warm_up(self, cfg, objects: dict) -> None:
        import math

        from handopt.families.fractal.evaluate import evaluate_fractal

        settings = self.settings(cfg)
        block = self.defaults(cfg)
        spec = spec_from_params({c: 2.0 if c == "n" else float(getattr(block, c).lo) for c in PARAM_COLUMNS}, settings)
        for shape in objects.values():
            evaluate_fractal(spec, shape, offsets=(0.0,), angle_step=2 * math.pi)

    def pair_cost(self, design: Design, n_orientations: float, group_size: int) -> float:
        return _depth_seconds(int(design.params["n"])) / UNIT_SECONDS * max(1, n_orientations)

    def evaluate(self, designs: list[Design], shape, settings: FractalSettings, prepared=None) -> list[dict]:
        from handopt.families.fractal.evaluate import evaluate_fractal

        outs = []
        for d in designs:
            out = evaluate_fractal(spec_from_params(d.params, settings), shape, offsets=settings.offsets,
                                   angle_step=settings.angle_step)
            out["valid"] = True
            outs.append(out)
        return outs

    def inspect(self, design: Design, shape, pose, command: str | None, cfg) -> dict:
        from handopt.families.fractal.evaluate import inspect_fractal

        return inspect_fractal(spec_from_params(design.params, self.settings(cfg)), shape, pose)
