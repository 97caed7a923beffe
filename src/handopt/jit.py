"""The numba decorators of handopt's kernels: :func:`kernel` and :func:`nrt_free`.

Every kernel compiles with ``cache=True`` and numba's numpy error model. Under numba's
default (the Python error model) each float and integer division first tests its divisor
for zero, to raise ``ZeroDivisionError``: a branch in the innermost loops of the
clearance and boundary kernels. No kernel divides by zero (every division that could is
guarded) and nothing catches the exception, so the numpy model gives the same floats,
bit for bit, and an energy-table kernel about 7 % faster (paired replays of captured
sweep calls). A division by zero, were one to happen, gives inf or nan (float) or
0 (integer), as numpy does.

**Kernels that only borrow arrays.**

numba's runtime counts references to every array atomically: each call of a compiled
function increments and decrements the count of each array argument (a locked
instruction, some 20 cycles), and its pruning pass cannot remove the pairs split
across branches. The clearance and bisection kernels are small functions called tens of
millions of times with up to 25 array arguments, and these counts took over half the
time of the energy tables (sampled with ``perf`` on an RRR finger and the L-shape).

:func:`nrt_free` compiles a kernel without the runtime (numba's ``_nrt=False``), as
numba compiled everything before it had one. Such a kernel, and every function it calls
that is not itself marked (the flag is inherited), may read and write the arrays it is
given, index and slice them, but must not allocate an array (numba refuses to compile
that), return an array, or call a function that returns one (the count would be
wrong). Results are bit for bit the same: only the bookkeeping differs.
"""
from __future__ import annotations

from numba import njit
from numba.core import cpu

# An internal option of numba (stable since 0.19, used by its own tests). Without it the
# kernels compile with the runtime: the same results, only slower.
_NRT_OPTION = hasattr(cpu.CPUTargetOptions, "_nrt")
_OPTIONS = {"cache": True, "error_model": "numpy"}


def kernel(signature=None, **options):
    """``njit(cache=True, error_model="numpy")``; use as ``@kernel``, ``@kernel(inline=...)``
    or ``@kernel("sig")``."""
    return _compile(signature, dict(_OPTIONS, **options))


def nrt_free(signature=None, **options):
    """:func:`kernel` without reference counting; use as ``@nrt_free`` or
    ``@nrt_free("sig", inline=...)``. See the module docstring for what such a kernel may do."""
    opts = dict(_OPTIONS, **options)
    if _NRT_OPTION:
        opts["_nrt"] = False
    return _compile(signature, opts)


def _compile(signature, opts):
    if callable(signature):
        return njit(**opts)(signature)
    if signature is None:
        return njit(**opts)
    return njit(signature, **opts)


def kernels_cached(modules) -> bool:
    """Whether numba's on-disk cache holds compiled kernels of ``modules`` (imported
    modules) for their current source, i.e. a run loads them instead of compiling them.

    Any one entry of a lazily compiled kernel counts: kernels called only from other
    kernels are compiled into their callers and never have entries of their own, and a
    fresh install (new source stamps) has none at all. Reads numba's cache index, an
    internal of numba: if that cannot be read the answer is True (nothing to announce),
    so a numba change costs a message, never a result.
    """
    from numba.core.registry import CPUDispatcher

    try:
        for mod in modules:
            for obj in vars(mod).values():
                # kernels given explicit signatures compile (and cache) when their module is
                # imported: their entries say nothing about the lazily compiled rest
                if (isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == mod.__name__
                        and obj._can_compile and obj._cache._cache_file._load_index()):
                    return True
    except Exception:  # numba internals moved: assume a warm cache
        return True
    return False
