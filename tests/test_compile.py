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
compiled kernels yet (a fresh checkout, as in CI), that compile runs before the first
test and is copied into it, so the rest of the session loads those kernels instead of
compiling them a second time (tests/compile_check.py).

Kernels compiled without the runtime (:mod:`handopt.jit`) must not return arrays: the
caller would release a reference it was never given. Every kernel is compiled by
:mod:`handopt.jit` (cached, numpy error model).
"""
import pytest
from compile_check import compile_report


@pytest.mark.slow
def test_kernels_compile_once_and_the_hot_ones_without_refcounts(tmp_path):
    got = compile_report(tmp_path)
    assert got["seen"] > 40  # the kernels and their callees did compile in that process
    # a first run knows it is one (and compiles before the workers start), a second does not
    assert got["cached_before"] == {"serial": False, "fractal": False}
    assert got["cached_after"] == {"serial": True, "fractal": True}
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
