"""The designs of a sweep config: every registered family's sample, duplicates dropped."""
from __future__ import annotations

from handopt.families.base import Design
from handopt.families.registry import in_config

__all__ = ["sample_designs", "stratified_sample"]


def sample_designs(cfg) -> list[Design]:
    """All unique designs of a config, in a deterministic order: the families in
    registration order, each in its own sampling order; a repeated design_id is kept once."""
    seen, unique = set(), []
    for fam, block in in_config(cfg):
        for d in fam.sample(cfg, block):
            if d.design_id not in seen:
                seen.add(d.design_id)
                unique.append(d)
    return unique


def stratified_sample(designs: list[Design], count: int, seed: int) -> list[Design]:
    """About ``count`` of ``designs`` (a config's, in its order): whole tasks (finger
    groups: a serial geometry on all its palms) drawn at random, seeded, in every
    (family, topology) in proportion to its share of the designs.

    ``sweep --limit N`` keeps the first N designs, which in a sampled study are the
    one-joint fingers; a sample sees every topology. Each stratum gets its share of
    ``count`` by largest remainder, as the nearest whole number of its tasks, and at
    least one task when ``count`` allows one per stratum, so the total is ``count`` to
    within a task per stratum. Returns the chosen designs in their config order; all of
    them when ``count`` ≥ their number.
    """
    import numpy as np

    from handopt.families.sampling import allocate
    from handopt.sweep.tasks import task_groups

    if count >= len(designs):
        return list(designs)
    strata: dict = {}
    for group in task_groups(designs):
        strata.setdefault((group[0].family, group[0].topology), []).append(group)
    keys = list(strata)
    sizes = [sum(len(g) for g in strata[k]) for k in keys]
    quotas = allocate(count, sizes, "proportional")
    if count >= len(keys):  # every topology seen: at least one task each
        quotas = [max(1, q) for q in quotas]
    rng = np.random.default_rng([int(seed), 0x5A3])
    chosen = set()
    for key, size, quota in zip(keys, sizes, quotas):
        groups = strata[key]
        n_groups = min(len(groups), max(1 if quota else 0, round(quota * len(groups) / size)))
        for i in rng.permutation(len(groups))[:n_groups]:
            chosen.update(d.design_id for d in groups[i])
    return [d for d in designs if d.design_id in chosen]
