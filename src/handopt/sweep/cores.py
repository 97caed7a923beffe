"""How many cores a sweep may use (light: the command line reads it for its help text)."""
from __future__ import annotations

__all__ = ["usable_cores"]


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the platform has one
    (a container or ``taskset`` may allow fewer than the machine has), else all."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1
