"""Designs of a sweep config: sampling, allocation and stable design ids (DESIGN.md §1, §8)."""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Design", "sample_designs", "design_id", "allocate", "SERIAL_PARAM_COLUMNS",
           "FRACTAL_PARAM_COLUMNS", "PARAM_COLUMNS", "serial_design_from_params"]

SERIAL_PARAM_COLUMNS = ("palm", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3")
FRACTAL_PARAM_COLUMNS = ("n", "d_w", "d_p", "level_scale", "r", "rho", "k_s", "k_c", "F_a", "theta_lim")
#: Each family's parameter columns, in result-column order.
PARAM_COLUMNS = {"serial": SERIAL_PARAM_COLUMNS, "fractal": FRACTAL_PARAM_COLUMNS}


@dataclass(frozen=True)
class Design:
    """One sampled design: family, topology and its parameters (SI), with a stable id."""

    design_id: str
    family: str
    topology: str
    params: dict = field(hash=False)

    def row(self) -> dict:
        """Result columns: every parameter its own column (NaN where it does not apply)."""
        cols = SERIAL_PARAM_COLUMNS + FRACTAL_PARAM_COLUMNS
        out = {"design_id": self.design_id, "family": self.family, "topology": self.topology}
        for c in cols:
            out[c] = float(self.params[c]) if c in self.params else math.nan
        return out


def _round(v):
    return round(float(v), 6) + 0.0  # + 0.0 turns -0.0 into 0.0


def design_id(family: str, topology: str, params: dict, model_settings: dict) -> str:
    """First 16 hex digits of SHA-256 over the canonical JSON of the design (§1)."""
    payload = {"family": family, "topology": topology,
               "params": {k: _round(v) for k, v in sorted(params.items())},
               "model": model_settings}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def allocate(total: int, weights, rule: str) -> list[int]:
    """Split ``total`` over groups by weight (largest remainder), or equally."""
    w = np.ones(len(weights)) if rule == "equal" else np.asarray(weights, float)
    exact = total * w / w.sum()
    base = np.floor(exact).astype(int)
    rest = total - base.sum()
    order = np.argsort(-(exact - base), kind="stable")  # ties: first group first
    base[order[:rest]] += 1
    return base.tolist()


def _sobol(dim: int, count: int, seed_text: str) -> np.ndarray:
    from scipy.stats import qmc

    seed = int(hashlib.sha256(seed_text.encode()).hexdigest()[:16], 16)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return qmc.Sobol(d=dim, scramble=True, seed=np.random.default_rng(seed)).random(count)


def _space(specs: list, sampler: str, count: int | None, seed_text: str) -> list[list[float]]:
    """Points of a parameter space: the product of discrete values, or Sobol points."""
    if sampler == "grid":
        return [list(p) for p in itertools.product(*(s.discrete() for s in specs))]
    u = _sobol(len(specs), count, seed_text)
    return [[s.sample(float(x)) for s, x in zip(specs, row)] for row in u]


def serial_design_from_params(topology: str, params: dict):
    """A :class:`SerialDesign` from result-column parameters."""
    from handopt.families.serial.design import SerialDesign

    k = len(topology)
    return SerialDesign(topology, params["palm"], tuple(params[f"d_{j + 1}"] for j in range(k)),
                        tuple(params[f"phi_{j + 1}"] for j in range(k)))


def _serial(cfg, fam) -> list[Design]:
    model = cfg.model_settings()
    model["family"] = "serial"
    topos = list(fam.topologies)
    palm_discrete = fam.palm.kind != "range"
    dims = [2 * len(t) + (0 if palm_discrete else 1) for t in topos]
    counts = allocate(fam.count, dims, fam.allocation) if fam.sampler == "sobol" else [None] * len(topos)
    out = []
    for topo, count in zip(topos, counts):
        specs, names = [], []
        for j in range(len(topo)):
            d, phi = fam.space_for(j)
            specs += [d, phi]
            names += [f"d_{j + 1}", f"phi_{j + 1}"]
        if not palm_discrete:
            specs.append(fam.palm)
            names.append("palm")
        if count == 0:
            continue
        points = _space(specs, fam.sampler, count, f"{cfg.seed}:serial:{topo}")
        palms = fam.palm.discrete() if palm_discrete else [None]
        for palm in palms:
            for p in points:
                params = dict(zip(names, p))
                if palm is not None:
                    params["palm"] = palm
                out.append(Design(design_id("serial", topo, params, model), "serial", topo, params))
    return out


def _fractal(cfg, fam) -> list[Design]:
    model = cfg.model_settings()
    model["family"] = "fractal"
    model["opening_max"] = _round(fam.opening_max)
    model["contact"] = fam.contact
    names = list(FRACTAL_PARAM_COLUMNS)
    specs = [getattr(fam, n) for n in names]
    points = _space(specs, fam.sampler, fam.count, f"{cfg.seed}:fractal")
    out = []
    for p in points:
        params = dict(zip(names, p))
        params["n"] = float(int(round(params["n"])))
        out.append(Design(design_id("fractal", f"n{int(params['n'])}", params, model), "fractal",
                          f"n{int(params['n'])}", params))
    return out


def sample_designs(cfg) -> list[Design]:
    """All unique designs of a config, in a deterministic order (duplicates dropped)."""
    designs = []
    if cfg.families.serial is not None:
        designs += _serial(cfg, cfg.families.serial)
    if cfg.families.fractal is not None:
        designs += _fractal(cfg, cfg.families.fractal)
    seen, unique = set(), []
    for d in designs:
        if d.design_id not in seen:
            seen.add(d.design_id)
            unique.append(d)
    return unique
