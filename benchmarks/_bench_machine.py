"""The machine-side figures of ``bench.py``: the numba compile time in fresh processes,
and the machine probe (one process against two at once).

Both run their work in child processes (``python -c`` snippets), so this module imports
nothing of handopt itself.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

__all__ = ["compile_time", "machine_probe"]

_COMPILE_SNIPPET = """
import math, time
t0 = time.perf_counter()
from handopt.families.serial.evaluate import evaluate_serial, evaluate_serial_group
from handopt.config import Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.objects import builtin
t1 = time.perf_counter()
res = Resolution(joint_samples=4, pose_step=0.03, angle_step=math.radians(60), commands=4)
ds = [SerialDesign("RRP", p, (0.04, 0.04, 0.03), (0.0, 0.0, 0.0)) for p in (0.06, 0.08)]
def calls():
    for obj in ("T1", "T7", "T8", "T9"):
        evaluate_serial(ds[0], builtin(obj), res)
        evaluate_serial_group(ds, builtin(obj), res, Constants(), 0, ["a", "b"])
calls()
t2 = time.perf_counter()
calls()
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def compile_time() -> tuple[list, list]:
    """(import s, first calls s, same calls again s) in a fresh process with no numba cache
    (``cold``), and the same in a second fresh process with that cache filled (``warm``)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, capture_output=True,
                             text=True, check=True).stdout.split()
        cold = [float(v) for v in out]
        warm = [float(v) for v in subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env,
                                                 capture_output=True, text=True, check=True).stdout.split()]
    return cold, warm


_PROBE_SNIPPET = """
import sys, time
import numpy as np
start, slot = float(sys.argv[1]), float(sys.argv[2])
a = np.ones(32 * 2 ** 20)  # 256 MiB: far beyond any cache
b = np.empty_like(a)
idx = np.random.default_rng(0).integers(0, a.size, 2 ** 22)

def loop():
    s = 0
    for i in range(12_000_000):
        s += i * i % 7

def copy():
    for _ in range(8):
        np.copyto(b, a)

def gather():
    for _ in range(8):
        a.take(idx)

best = [float("inf")] * 3
k = 0
for _ in range(2):
    for m, f in enumerate((loop, copy, gather)):
        while time.time() < start + k * slot:  # every process starts each probe together
            time.sleep(0.001)
        t = time.perf_counter()
        f()
        best[m] = min(best[m], time.perf_counter() - t)
        k += 1
print(best[0], 2 * a.nbytes * 8 / best[1] / 1e9, 8 * idx.size / best[2] / 1e6)
"""


def machine_probe(copies: int, slot: float = 3.0) -> np.ndarray:
    """(loop s, copy GB/s, random reads M/s) of each of ``copies`` processes that run
    every probe at the same moment, best of two: a pure-Python loop, a 256 MiB memory copy
    and random 8-byte reads from it. Against one process alone, they show how far the
    machine's cores, memory bandwidth and memory latency hold up with two busy processes,
    which bounds any code's 2-worker speed-up (a host's shared caches and other tenants
    are not visible from inside a VM)."""
    start = f"{time.time() + 2.0}"
    procs = [subprocess.Popen([sys.executable, "-c", _PROBE_SNIPPET, start, str(slot)], stdout=subprocess.PIPE,
                              text=True) for _ in range(copies)]
    return np.array([[float(v) for v in p.communicate()[0].split()] for p in procs])
