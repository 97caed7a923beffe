"""A sweep's progress display: a bar on a terminal, a line now and then in a log.

Both count the work in the cost units of :mod:`handopt.sweep.cost`, not in pairs: a sweep
runs its three-joint fingers first, which cost about six times a one- or two-joint pair,
so a percentage of pairs would lag behind the work and the remaining time would be far
too long for most of a run. Both show the pairs done beside it. Nothing here affects a
result.
"""
from __future__ import annotations

import bisect
import sys
import time

from handopt.sweep.cost import object_orientations, pair_cost

__all__ = ["progress_display", "format_duration"]

#: When the first log line comes (seconds): after the numba compile of a first run (about
#: a minute), so that its rate is the work's; a short sweep prints none.
LOG_FIRST = 120.0
#: The least time between two lines (seconds); later gaps are a tenth of the time elapsed,
#: so a run of minutes gets a line a minute and a run of hours a few dozen in all.
LOG_GAP = 60.0


def format_duration(seconds: float) -> str:
    """'45 s', '17 min', '1 h 05 min' (rounded down to what the unit shows)."""
    s = max(0, int(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class _Work:
    """The cost units of a sweep's tasks, and how many of them and of the pairs are done."""

    def __init__(self, tasks, objects, angle_step: float):
        self._orient = object_orientations(objects, angle_step)
        # designs sharing a task share its finger tables; rows carry the design, not the task
        self._group = {d.design_id: len(ds) for ds, _ in tasks for d in ds}
        self._design = {d.design_id: d for ds, _ in tasks for d in ds}
        self.pairs = sum(len(ds) * len(keys) for ds, keys in tasks)
        self.tasks = len(tasks)
        self.total = sum(self.cost(d.design_id, k) for ds, keys in tasks for d in ds for k in keys)
        self.pairs_done = 0
        self.done = 0

    def cost(self, design_id, key) -> int:
        # whole hundredths, so that the sum of the rows' costs ends exactly at the total
        return round(100 * pair_cost(self._design[design_id], self._orient.get(key, 1),
                                     self._group.get(design_id, 1)))

    def add(self, rows) -> int:
        units = sum(self.cost(r["design_id"], r["object"]) for r in rows)
        self.pairs_done += len(rows)
        self.done += units
        return units


class _Bar:
    """A tqdm bar over the work; the pairs done are its label."""

    def __init__(self, work: _Work):
        from tqdm import tqdm

        self._work = work
        self._bar = tqdm(total=work.total, desc=self._label(), file=sys.stderr, smoothing=0.05,
                         bar_format="{l_bar}{bar}| [{elapsed}<{remaining}]")

    def _label(self) -> str:
        return f"{self._work.pairs_done}/{self._work.pairs} pairs"

    def advance(self, rows) -> None:
        units = self._work.add(rows)
        self._bar.set_description_str(self._label(), refresh=False)
        self._bar.update(units)

    def close(self) -> None:
        self._bar.close()


class _Lines:
    """One line now and then through ``log``, for a stderr that is a file or a pipe (a
    carriage-return bar would be one endless line there):
    ``handopt: 12345/62500 pairs, 23 % of the work, in 17 min; about 56 min left``,
    after one at the start with the pairs and tasks to run. The first progress line
    comes after :data:`LOG_FIRST` seconds, the next ones after a tenth of the time
    elapsed (at least :data:`LOG_GAP`), so a short sweep prints none.

    The time left is the work left at the rate of the last half of the time elapsed: the
    start of a run (the numba compile, the first tasks still running) would otherwise
    weigh on every later estimate."""

    def __init__(self, work: _Work, log, clock=time.monotonic):
        self._work = work
        self._log = log
        self._clock = clock
        self._t0 = clock()
        self._next = self._t0 + LOG_FIRST
        self._times = [self._t0]  # (time, work done) at every advance, for the rate
        self._done = [0]
        # a sweep under nohup or in a batch job says at once that it started, and what it does
        log(f"handopt: {work.pairs} pairs to evaluate in {work.tasks} tasks; progress lines from "
            f"{format_duration(LOG_FIRST)} on")

    def _rate(self, now: float) -> float:
        """Work units per second over the last half of the time elapsed (0: none done)."""
        k = bisect.bisect_right(self._times, self._t0 + 0.5 * (now - self._t0)) - 1
        span = now - self._times[k]
        return (self._work.done - self._done[k]) / span if span > 0 else 0.0

    def advance(self, rows) -> None:
        self._work.add(rows)
        now = self._clock()
        w = self._work
        self._times.append(now)
        self._done.append(w.done)
        if now < self._next or w.done >= w.total:
            return  # the sweep's own summary line reports the end
        elapsed = now - self._t0
        self._next = now + max(LOG_GAP, 0.1 * elapsed)
        frac = w.done / w.total if w.total else 1.0
        rate = self._rate(now)
        left = f"; about {format_duration((w.total - w.done) / rate)} left" if rate > 0 else ""
        self._log(f"handopt: {w.pairs_done}/{w.pairs} pairs, {int(100 * frac)} % of the work, "
                  f"in {format_duration(elapsed)}{left}")

    def close(self) -> None:
        pass


def progress_display(tasks, objects, angle_step: float, enabled: bool | None, log, clock=time.monotonic):
    """The display for a sweep's ``tasks``, or None.

    Parameters
    ----------
    objects : dict
        Object key → shape (for its number of orientations).
    angle_step : float
        The pose grid's θ step (rad).
    enabled : bool or None
        True: a bar; False: nothing; None: a bar when stderr is a terminal, else log lines.
    log : callable
        Takes one line (the log lines' destination).
    """
    if enabled is False or not tasks:
        return None
    work = _Work(tasks, objects, angle_step)
    if enabled or (enabled is None and sys.stderr.isatty()):
        return _Bar(work)
    return _Lines(work, log, clock)
