"""How the kernels compile: once per argument type, and the hot ones without numba's
reference counting.

numba types a loop counter that starts at 0 as ``Literal[int](0)`` until inference
widens it, and a call typed meanwhile compiles its callee for that literal as well; a
literal argument at a call site does the same for good. Such copies cost about 9 s of a
41 s first-run compile before they were removed. Literal booleans are kept on purpose:
they select the exact or the bounding mode of a clearance kernel.

The check needs an empty numba cache (kernels loaded from the cache never compile their
callees), so it runs in a fresh process, compiling into an empty directory, and takes as
long as a first run's compile. When the session's own cache has no compile of the lazily
compiled kernels yet (a fresh checkout, as in CI), that process's compiles are copied
into it; this module runs first (tests/conftest.py), so the rest of the session loads
those kernels instead of compiling them a second time (with pytest-xdist, the other
workers compile what they need meanwhile, into the same cache).

Kernels compiled without the runtime (:mod:`handopt.jit`) must not return arrays: the
caller would release a reference it was never given. Every kernel is compiled by
:mod:`handopt.jit` (cached, numpy error model).
"""
import importlib
import json
import os
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

_SNIPPET = r"""
import importlib, json, math, pkgutil
from numba.core import types
from numba.core.registry import CPUDispatcher
import handopt
from handopt.families.serial.evaluate import evaluate_serial, evaluate_serial_group
from handopt.config import Constants
from handopt.families.serial.design import SerialDesign
from handopt.config import Resolution
from handopt.objects import builtin

res = Resolution(joint_samples=4, pose_step=0.03, angle_step=math.radians(60), commands=4)
ds = [SerialDesign("RPR", p, (0.04, 0.03, 0.03), (0.1, 0.0, -0.2)) for p in (0.06, 0.08)]
for obj in ("T1", "T7", "T9"):  # 2-D and 3-D wrench spaces, one- and two-set tables
    evaluate_serial(ds[0], builtin(obj), res)
    evaluate_serial_group(ds, builtin(obj), res, Constants(), 0, ["a", "b"])
import numpy as np
from handopt.families.fractal.design import FractalSpec
from handopt.families.fractal.grasp import solve_grasp
from handopt.families.fractal.kernels.potential import objective
from handopt.families.fractal.potential import hand_arrays, shape_arrays
spec = FractalSpec.from_params(n=2)
for obj in ("T1", "T3", "T9"):  # circular, convex, concave
    solve_grasp(spec, builtin(obj), (0.0, 0.0, 0.3))
    for order in (1, 2):  # the L-BFGS-B fallback's entry point, called from Python
        objective(order, np.zeros(7), np.zeros(10), np.arange(3, 10), np.ones(7), hand_arrays(spec),
                  shape_arrays(builtin(obj)))
seen, literal, nrt_off, returns_array, options = 0, {}, set(), [], {}
for info in pkgutil.walk_packages(handopt.__path__, "handopt."):
    if info.name.endswith("__main__"):
        continue  # importing it runs the command line
    mod = importlib.import_module(info.name)
    for name, obj in vars(mod).items():
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == info.name:
            seen += len(obj.signatures)
            cached = type(obj._cache).__name__ != "NullCache"
            if not cached or obj.targetoptions.get("error_model") != "numpy":
                options[info.name + "." + name] = [cached, str(obj.targetoptions.get("error_model"))]
            bad = [str(s) for s in obj.signatures if any(isinstance(t, types.IntegerLiteral) for t in s)]
            if bad:
                literal[info.name + "." + name] = bad
            for sig, cres in obj.overloads.items():
                if not cres.target_context.enable_nrt:
                    nrt_off.add(name)
                    rt = cres.signature.return_type
                    if isinstance(rt, types.Array) or any(isinstance(t, types.Array)
                                                          for t in getattr(rt, "types", ())):
                        returns_array.append(name)
print(json.dumps({"seen": seen, "literal": literal, "nrt_off": sorted(nrt_off),
                  "returns_array": returns_array, "options": options}))
"""


def _handopt_modules() -> list:
    import handopt

    return [importlib.import_module(info.name) for info in pkgutil.walk_packages(handopt.__path__, "handopt.")
            if not info.name.endswith("__main__")]


def _lazy_kernels(modules) -> list:
    """The cached kernels of ``modules`` that compile on first call (not those given
    signatures, which compile or load when imported)."""
    from numba.core.registry import CPUDispatcher

    return [obj for mod in modules for obj in vars(mod).values()
            if isinstance(obj, CPUDispatcher) and not obj.signatures
            and getattr(getattr(obj, "_cache", None), "_cache_file", None) is not None]


def _share_compile(compiled: Path) -> int:
    """Copy the compiles in ``compiled`` (a NUMBA_CACHE_DIR) into the cache this session
    uses, when it holds none of handopt's kernels yet; returns the kernels copied."""
    from numba.core.caching import _CacheLocator

    from handopt.jit import kernels_cached

    modules = _handopt_modules()
    if kernels_cached(modules):
        return 0
    lazy = _lazy_kernels(modules)
    copied = 0
    for k in lazy:
        index = Path(k._cache._cache_file._index_path)
        src = compiled / _CacheLocator.get_suitable_cache_subpath(k.py_func.__code__.co_filename)
        files = sorted(src.glob(index.stem + ".*nb[ic]"))
        if (src / index.name).exists():
            try:
                index.parent.mkdir(parents=True, exist_ok=True)
                for f in files:  # by rename: another test worker may be loading this cache
                    tmp = index.parent / f"{f.name}.{os.getpid()}.tmp"
                    shutil.copyfile(f, tmp)
                    os.replace(tmp, index.parent / f.name)
            except OSError:  # only a saving: the session then compiles what it needs itself
                return copied
            copied += 1
    return copied


@pytest.mark.slow
def test_kernels_compile_once_and_the_hot_ones_without_refcounts(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", _SNIPPET], env=env, capture_output=True, text=True,
                         check=True).stdout
    _share_compile(tmp_path)
    got = json.loads(out.strip().splitlines()[-1])
    assert got["seen"] > 40  # the kernels and their callees did compile in that process
    assert got["literal"] == {}
    # the clearance, bisection, transform and hull kernels (where the counts cost most)
    hot = {"shape_segment_distance", "seg_polygon_dist", "_moving", "_screen", "_sources_at", "_bisect",
           "_lane_rows", "_collide", "_pass", "_transform", "_component_edges", "_radius3", "plane", "_edge_gradient",
           "segment_witness", "_pass_labels", "_best_edge_into",
           "_seg_ellipse_dist", "point_ellipse_dist", "seg_box_dist"}
    assert hot <= set(got["nrt_off"])
    assert got["returns_array"] == []
    # every kernel caches its compile and skips the divisor tests (handopt.jit.kernel)
    assert got["options"] == {}
