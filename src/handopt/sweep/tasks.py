"""Evaluating one sweep task (designs of one family × objects) into result rows."""
from __future__ import annotations

import time
import traceback

from handopt.families.base import Design, result_row
from handopt.families.registry import get, in_config
from handopt.sweep.alloc import tune_allocator

__all__ = ["settings_from_config", "resolve_objects", "evaluate_task", "task_groups", "failed_rows"]


def settings_from_config(cfg) -> dict:
    """{family: its worker settings} for the families ``cfg`` sweeps (small, picklable)."""
    return {fam.name: fam.settings(cfg) for fam, _ in in_config(cfg)}


def resolve_objects(cfg) -> dict:
    """Object key → Shape for every object of a config."""
    from handopt.objects import builtin, load_object_file

    return {ref.key: (load_object_file(ref.path) if ref.path else builtin(ref.key)) for ref in cfg.objects}


def _reraise_interrupt(exc: BaseException) -> None:
    """Re-raise an interrupt hidden in ``exc``'s chain. A signal handler that raises while
    a numba kernel returns surfaces as ``SystemError(... returned a result with an
    exception set)`` caused by the KeyboardInterrupt: an interrupt, not a failed pair."""
    seen = set()
    e = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if not isinstance(e, Exception):
            raise e
        e = e.__cause__ or e.__context__


def _error_text(exc: Exception) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"


def failed_rows(designs, keys, reason: str) -> list[dict]:
    """Rows recording every (design, object) pair of a task as failed with ``reason``."""
    return [result_row(d, get(d.family), k, error=reason) for d in designs for k in keys]


def _alone(fam, design: Design, key: str, shape, st) -> dict:
    """One pair on its own; an evaluation that raises gives a row with its error."""
    t0 = time.perf_counter()
    try:
        out = fam.evaluate([design], shape, st)[0]
    except Exception as exc:  # recorded, the sweep goes on (exit code 1 at the end)
        _reraise_interrupt(exc)
        return result_row(design, fam, key, error=_error_text(exc), seconds=time.perf_counter() - t0)
    return result_row(design, fam, key, out, bool(out.get("valid", True)), seconds=time.perf_counter() - t0)


def evaluate_task(designs: list[Design], objects: list, settings: dict) -> list[dict]:
    """Rows of every (design, object) of one task: designs of one family that
    :func:`task_groups` put together (they may share work across the objects).

    ``objects`` is a list of ``(key, shape)``; ``settings`` maps a family to its worker
    settings (:func:`settings_from_config`). If the shared evaluation raises, the designs
    are evaluated one at a time, so that an error is recorded against the pair that caused
    it. Every backend runs its tasks through here, so this is where a worker process
    tunes its allocator (:mod:`.alloc`).
    """
    tune_allocator()
    fam = get(designs[0].family)
    st = settings[fam.name]
    if len(designs) == 1:
        return [_alone(fam, designs[0], key, shape, st) for key, shape in objects]
    # what does not depend on the object: once for all of them
    t0 = time.perf_counter()
    try:
        prepared = fam.prepare(designs, st)
    except Exception as exc:
        _reraise_interrupt(exc)
        prepared = None  # each object's evaluation tries again, and records its error
    prep_share = (time.perf_counter() - t0) / (max(len(objects), 1) * len(designs))
    rows = []
    for key, shape in objects:
        t1 = time.perf_counter()
        try:
            outs = fam.evaluate(designs, shape, st, prepared)
        except Exception as exc:
            _reraise_interrupt(exc)
            rows += [_alone(fam, d, key, shape, st) for d in designs]
            continue
        share = (time.perf_counter() - t1) / len(designs)
        rows += [result_row(d, fam, key, out, bool(out.get("valid", True)),
                            seconds=out.get("eval_seconds", share) + prep_share)
                 for d, out in zip(designs, outs)]
    return rows


def task_groups(designs: list[Design]) -> list[list[Design]]:
    """Designs grouped into tasks by their family's
    :meth:`~handopt.families.base.Family.task_key`, in first-appearance order (serial
    designs differing only in palm width share a task, and so their finger tables)."""
    groups: dict = {}
    for d in designs:
        groups.setdefault((d.family, get(d.family).task_key(d)), []).append(d)
    return list(groups.values())
