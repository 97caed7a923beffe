"""The designs of a sweep config: every registered family's sample, duplicates dropped."""
from __future__ import annotations

from handopt.families.base import Design
from handopt.families.registry import in_config

__all__ = ["sample_designs"]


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
