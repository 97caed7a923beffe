"""A handopt plugin for the robustness tests: faults on request, through the family seam.

Loaded with ``HANDOPT_PLUGINS=handopt_faults`` (this folder on ``PYTHONPATH``) in the
command line's process and in every worker. It wraps each registered family's
``prepare`` and ``evaluate``:

- ``HANDOPT_FAULT_KILL_DESIGN=<design_id>``: a worker process that is handed that
  design dies at once (exit 1), as a crashed worker would. The first process that loads
  the plugin (the command line's) never does: it records its pid in
  ``HANDOPT_FAULT_PARENT``, which its workers inherit (set it to ``-1`` beforehand for
  workers that no plugin-loading process starts, as a Dask cluster's);
- ``HANDOPT_FAULT_HOLD_AFTER=<n>``: every task after the first ``n`` that a process
  runs waits five minutes before it starts, so that a test's signal is sure to find
  the sweep running with ``n`` tasks finished.
"""
from __future__ import annotations

import os
import time

from handopt.families.registry import FAMILIES

KILL = os.environ.get("HANDOPT_FAULT_KILL_DESIGN")
HOLD = os.environ.get("HANDOPT_FAULT_HOLD_AFTER")
PARENT = os.environ.setdefault("HANDOPT_FAULT_PARENT", str(os.getpid()))
_started: set = set()  # the tasks this process has begun, by their first design


def _faulty(method):
    def wrapped(designs, *args, **kwargs):
        ids = [d.design_id for d in designs]
        if KILL in ids and str(os.getpid()) != PARENT:
            os._exit(1)
        if HOLD is not None and ids[0] not in _started:
            _started.add(ids[0])
            if len(_started) > int(HOLD):
                time.sleep(300)
        return method(designs, *args, **kwargs)

    return wrapped


for _fam in FAMILIES.values():
    _fam.prepare = _faulty(_fam.prepare)
    _fam.evaluate = _faulty(_fam.evaluate)
