"""Planning a sweep: its (design, object) pairs not yet done, as tasks, longest first."""
from __future__ import annotations

from handopt.families.registry import get
from handopt.sweep.cost import task_cost
from handopt.sweep.tasks import task_groups

__all__ = ["plan_tasks", "SPLIT_PER_WORKER"]

#: A sweep with fewer single-design tasks of a splittable family
#: (:attr:`~handopt.families.base.Family.splittable`, the fractal one) to run than this
#: many per worker gives each of their pairs its own task. A fractal design's task costs
#: by its depth (a depth-4 one some twenty times a depth-1 one), so with one task per
#: design the last deep one runs alone while the other workers idle
#: (``configs/fractal.yaml`` with ``-j 2``, before the solver was compiled: 38 s of 49 s
#: on one depth-4 task). With this many or more, or with one worker (nothing to
#: balance), per-design tasks do as well, and splitting them would multiply the part
#: files by the object count (every finished task writes one, and a resume reads every
#: one).
SPLIT_PER_WORKER = 8


def plan_tasks(designs: list, keys: list, done: set, jobs: int = 1,
               orientation_counts: dict | None = None) -> tuple[list, int]:
    """Tasks ``(designs, object keys)`` for the pairs not in ``done``, and the skip count.

    A task is a group of :func:`~handopt.sweep.tasks.task_groups` (serial designs
    differing only in palm width, so that their finger tables are computed once); a group
    whose designs need different objects (a run cut by ``--limit``, say) is split into one
    task per design. A splittable family's design is one task, or one task per (design,
    object) pair when ``jobs`` > 1 and fewer than :data:`SPLIT_PER_WORKER` × ``jobs`` such
    designs are left to run.

    Tasks come longest first by estimated cost (:func:`~handopt.sweep.cost.task_cost`;
    ``orientation_counts`` maps an object key to its orientations on the pose grid), ties
    in sampling order: the short ones fill the workers at the end, and the progress rate
    seen early is the slow part's. Results do not depend on any of it.
    """
    grouped, alone, skipped = [], [], 0
    for group in task_groups(designs):
        todo = [(d, tuple(k for k in keys if (d.design_id, k) not in done)) for d in group]
        skipped += sum(len(keys) - len(t) for _, t in todo)
        todo = [(d, t) for d, t in todo if t]
        if not todo:
            continue
        if get(group[0].family).splittable and len(group) == 1:
            alone.extend(todo)
        elif len({t for _, t in todo}) == 1:
            grouped.append((tuple(d for d, _ in todo), todo[0][1]))
        else:
            grouped.extend(((d,), t) for d, t in todo)
    if jobs <= 1 or len(alone) >= SPLIT_PER_WORKER * jobs:
        grouped += [((d,), t) for d, t in alone]
    else:
        grouped += [((d,), (k,)) for d, t in alone for k in t]
    grouped.sort(key=lambda t: -task_cost(t[0], t[1], orientation_counts))
    return grouped, skipped
