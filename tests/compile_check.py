"""The compile check's first-run compile (tests/test_compile.py), shared with the session.

The check compiles every kernel in a fresh process with an empty numba cache. On a cold
session cache (a fresh checkout, as in CI) that compile is done once, before any test
runs (:func:`warm_up`, called from tests/conftest.py), and copied into the session's
cache, so no test compiles a kernel a second time: with pytest-xdist the first worker
to take a file lock compiles, the others wait for it and then load the kernels.
"""
import importlib
import json
import os
import pkgutil
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no warm-up, the check compiles when it runs
    fcntl = None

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

from handopt.families.registry import get as family
FAMILIES = ("serial", "fractal")
# nothing has run yet, though importing has compiled the typed kernels: the cache is cold
cached_before = {f: family(f).kernels_cached() for f in FAMILIES}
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
cached_after = {f: family(f).kernels_cached() for f in FAMILIES}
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
                  "returns_array": returns_array, "options": options,
                  "cached_before": cached_before, "cached_after": cached_after}))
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


def _run(cache: Path) -> dict:
    """Compile everything into the empty numba cache ``cache``, in a fresh process;
    returns the snippet's report (raises CalledProcessError when it fails)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", _SNIPPET], env=env, capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def shared_dir(run: str | None = None) -> Path:
    """The directory the pytest-xdist workers of test run ``run`` share (default: this
    worker's run; this process's own without xdist)."""
    run = run or os.environ.get("PYTEST_XDIST_TESTRUNUID") or f"pid{os.getpid()}"
    return Path(tempfile.gettempdir()) / f"handopt-compile-check-{run}"


def warm_up() -> None:
    """On a cold session cache, run the compile check's compile now and share it; a
    failure is left for the test itself to report."""
    from handopt.jit import kernels_cached

    if fcntl is None or kernels_cached(_handopt_modules()):
        return
    shared = shared_dir()
    shared.mkdir(exist_ok=True)
    with open(shared / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # the other workers wait here for the compile
        report = shared / "report.json"
        if report.exists() or (shared / "failed").exists():
            return
        cache = shared / "cache"
        try:
            got = _run(cache)
        except subprocess.CalledProcessError:
            (shared / "failed").touch()
            return
        _share_compile(cache)
        shutil.rmtree(cache, ignore_errors=True)
        report.write_text(json.dumps(got))


def compile_report(tmp_path: Path) -> dict:
    """The compile check's report: the warm-up's when this session ran one, else a
    compile into ``tmp_path`` now (shared with the session when its cache is cold)."""
    report = shared_dir() / "report.json"
    if report.exists():
        return json.loads(report.read_text())
    got = _run(tmp_path)
    _share_compile(tmp_path)
    return got
