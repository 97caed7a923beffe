"""Sampling a family's parameter space: allocation, scrambled Sobol points, grids (§8).

The families' samplers (:meth:`handopt.families.base.Family.sample`) build on these, so
every family draws its points the same way from the same seed text.
"""
from __future__ import annotations

import hashlib
import itertools
import warnings

import numpy as np

__all__ = ["allocate", "sobol", "space_points"]


def allocate(total: int, weights, rule: str) -> list[int]:
    """Split ``total`` over groups by weight (largest remainder), or equally.

    >>> allocate(10, [2, 4, 6], "proportional")
    [2, 3, 5]
    >>> allocate(10, [2, 4, 6], "equal")
    [4, 3, 3]
    """
    w = np.ones(len(weights)) if rule == "equal" else np.asarray(weights, float)
    exact = total * w / w.sum()
    base = np.floor(exact).astype(int)
    rest = total - base.sum()
    order = np.argsort(-(exact - base), kind="stable")  # ties: first group first
    base[order[:rest]] += 1
    return base.tolist()


def sobol(dim: int, count: int, seed_text: str) -> np.ndarray:
    """``count`` scrambled Sobol points in [0, 1)^``dim``, seeded by the text's SHA-256."""
    from scipy.stats import qmc

    seed = int(hashlib.sha256(seed_text.encode()).hexdigest()[:16], 16)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return qmc.Sobol(d=dim, scramble=True, seed=np.random.default_rng(seed)).random(count)


def space_points(specs: list, sampler: str, count: int | None, seed_text: str) -> list[list[float]]:
    """Points of a parameter space of :class:`~handopt.config.ParamSpec` s: the product
    of their discrete values (``grid``), or ``count`` Sobol points (``sobol``)."""
    if sampler == "grid":
        return [list(p) for p in itertools.product(*(s.discrete() for s in specs))]
    u = sobol(len(specs), count, seed_text)
    return [[s.sample(float(x)) for s, x in zip(specs, row)] for row in u]
