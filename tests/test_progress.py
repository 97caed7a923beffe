"""Progress on long sweeps: the bar, the log lines where stderr is no terminal, and the
work each pair weighs in them."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from handopt.config import load_config
from handopt.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "data" / "tiny.yaml"


def test_progress_counts_fractal_pairs_by_depth(monkeypatch):
    """A depth-4 pair is about twenty times the work of a depth-1 pair on the display."""
    import io
    from types import SimpleNamespace as NS

    from handopt.sweep.progress import progress_display

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    deep, shallow = (NS(family="fractal", topology=f"n{n}", design_id=f"n{n}", params={"n": n}) for n in (4, 1))
    now = [0.0]
    lines = []
    disp = progress_display([((deep,), ["T1"]), ((shallow,), ["T1"])], {"T1": NS(symmetry_order=0)}, 0.26,
                            None, lines.append, clock=lambda: now[0])
    now[0] = 240.0
    disp.advance([{"family": "fractal", "topology": "n4", "design_id": "n4", "object": "T1"}])
    assert lines[-1].startswith("handopt: 1/2 pairs, 95 % of the work")  # 0.119 / (0.119 + 0.006)


def test_progress_counts_work_and_pairs(tmp_path, capsys):
    from handopt.families.base import Design
    from handopt.families.serial.cost import SERIAL_TOPOLOGY_COST, UNIT_SECONDS
    from handopt.families.serial.grids import orientations
    from handopt.sweep.cost import pair_cost as cost

    def pair_cost(family, topology, n_orient, group_size=5, depth=1):
        return cost(Design("x", family, topology, {"n": float(depth)}), n_orient, group_size)
    from handopt.objects import builtin

    s = run_sweep(load_config(TINY), tmp_path / "r.parquet", jobs=1, progress=True)
    err = capsys.readouterr().err
    assert s.done == 12
    # the bar ends at all the work and all the pairs, whatever their costs
    assert "100%" in err and "12/12 pairs" in err
    # a three-joint finger and the L and T (24 orientations at 15°) weigh most
    assert orientations(builtin("T9").symmetry_order, math.radians(15)) == 24
    assert orientations(builtin("T1").symmetry_order, math.radians(15)) == 1
    assert orientations(builtin("T3").symmetry_order, math.radians(15)) == 6
    assert pair_cost("serial", "RRR", 24) == 24 * SERIAL_TOPOLOGY_COST["RRR"]
    assert min(SERIAL_TOPOLOGY_COST[t] for t in SERIAL_TOPOLOGY_COST if len(t) == 3) > \
        max(SERIAL_TOPOLOGY_COST[t] for t in SERIAL_TOPOLOGY_COST if len(t) < 3)
    # a design alone in its task computes the finger tables a group of five shares
    assert pair_cost("serial", "RRR", 24, group_size=1) > 4 * pair_cost("serial", "RRR", 24)
    assert pair_cost("serial", "R", 1, group_size=1) == pytest.approx(2.04)
    assert pair_cost("serial", "R", 1, group_size=5) == pytest.approx(1.0)
    # a fractal pair costs by depth, per orientation (0.006, 0.008, 0.038, 0.119 s for
    # depths 1-4, then three times per level), in the serial unit (one orientation of an
    # R pair, 0.053 s over T1-T10's mean 10.4 orientations)
    assert pair_cost("fractal", "n1", 1, depth=1) * UNIT_SECONDS == pytest.approx(0.006)
    assert UNIT_SECONDS == pytest.approx(0.053 / np.mean(
        [orientations(builtin(f"T{i}").symmetry_order, math.radians(15)) for i in range(1, 11)]))
    assert pair_cost("fractal", "n4", 24, depth=4) == pytest.approx(24 * pair_cost("fractal", "n4", 1, depth=4))
    by_depth = [pair_cost("fractal", f"n{n}", 24, depth=n) for n in range(1, 7)]
    assert [c / by_depth[0] for c in by_depth] == pytest.approx(
        [1, 0.008 / 0.006, 0.038 / 0.006, 0.119 / 0.006, 3 * 0.119 / 0.006, 9 * 0.119 / 0.006])
    assert pair_cost("fractal", "n3", 24, group_size=1, depth=3) == by_depth[2]


def test_log_lines_pace_and_estimate(monkeypatch):
    """Where stderr is no terminal, progress comes as log lines: none in the first two
    minutes, then one per max(minute, a tenth of the time elapsed), counting work, not pairs."""
    import io
    from types import SimpleNamespace as NS

    monkeypatch.setattr(sys, "stderr", io.StringIO())  # not a terminal, even under pytest -s

    from handopt.sweep.progress import LOG_FIRST, format_duration, progress_display

    rrr = NS(family="serial", topology="RRR", design_id="a")
    rs = [NS(family="serial", topology="R", design_id=i) for i in "bcd"]
    tasks = [((rrr,), ["T9"])] + [((r,), ["T9"]) for r in rs]
    objects = {"T9": NS(symmetry_order=1)}
    now = [0.0]
    lines = []
    disp = progress_display(tasks, objects, math.radians(15), None, lines.append, clock=lambda: now[0])
    row = lambda d: [{"family": d.family, "topology": d.topology, "design_id": d.design_id,  # noqa: E731
                      "object": "T9"}]
    assert lines == ["handopt: 4 pairs to evaluate in 4 tasks; progress lines from 2 min on"]
    lines.clear()
    now[0] = LOG_FIRST - 1
    disp.advance(row(rrr))
    assert lines == []  # too early
    now[0] = 240.0
    disp.advance(row(rs[0]))
    # alone in their tasks, an RRR pair weighs 0.74 + 30.76 * 5 = 154.54 and an R pair
    # 0.74 + 0.26 * 5 = 2.04: (154.54 + 2.04) / (154.54 + 3 * 2.04) = 97.5 % of the work
    # after half the pairs; since the last half of the time (from t = 119 s) the rate was
    # one R in 121 s, and two Rs are left: 242 s
    assert lines == ["handopt: 2/4 pairs, 97 % of the work, in 4 min; about 4 min left"]
    now[0] = 290.0
    disp.advance(row(rs[1]))
    assert len(lines) == 1  # the next line comes a minute after the last one at the earliest
    now[0] = 1000.0
    disp.advance(row(rs[2]))
    assert len(lines) == 1  # the sweep's own summary reports the end
    assert format_duration(59.9) == "59 s" and format_duration(61) == "1 min"
    assert format_duration(3600 + 5 * 60 + 30) == "1 h 05 min"
    assert progress_display(tasks, objects, 0.26, False, lines.append) is None
    assert progress_display([], objects, 0.26, None, lines.append) is None


def test_log_lines_interval_grows_with_elapsed_time(monkeypatch):
    import io
    from types import SimpleNamespace as NS

    monkeypatch.setattr(sys, "stderr", io.StringIO())

    from handopt.sweep.progress import progress_display

    tasks = [((NS(family="serial", topology="RR", design_id=i),), ["T1"]) for i in range(1000)]
    now = [0.0]
    lines = []
    disp = progress_display(tasks, {"T1": NS(symmetry_order=0)}, 0.26, None, lines.append, clock=lambda: now[0])
    assert lines.pop(0).startswith("handopt: 1000 pairs to evaluate in 1000 tasks;")
    times = []
    for i in range(999):
        now[0] = 10.0 * (i + 1)  # a pair every 10 s: 10,000 s in all
        n = len(lines)
        disp.advance([{"family": "serial", "topology": "RR", "design_id": i, "object": "T1"}])
        if len(lines) > n:
            times.append(now[0])
    gaps = np.diff(times)
    assert times[0] == 120.0 and gaps[0] == 60.0
    assert gaps[-1] >= 0.1 * times[-2] > 60.0  # a tenth of the elapsed time, later on
    assert 20 < len(times) < 50  # a few dozen lines in 2 h 45 min, not one a minute
    assert lines[0].startswith("handopt: 12/1000 pairs, 1 % of the work, in 2 min; about ")


def test_log_lines_time_left_forgets_a_slow_start(monkeypatch):
    """Ten minutes of compiling and long first tasks, then a pair every 10 s: the time
    left is that of the current rate once the start is out of the last half of the run
    (the overall average would say twice as much at 20 min: 1 h 51 min)."""
    import io
    from types import SimpleNamespace as NS

    from handopt.sweep.progress import progress_display

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    tasks = [((NS(family="serial", topology="R", design_id=i),), ["T1"]) for i in range(400)]
    now = [0.0]
    lines = []
    disp = progress_display(tasks, {"T1": NS(symmetry_order=0)}, 0.26, None, lines.append, clock=lambda: now[0])
    row = lambda i: [{"family": "serial", "topology": "R", "design_id": i, "object": "T1"}]  # noqa: E731
    now[0] = 600.0
    disp.advance(row(0))  # the first pair after 10 minutes
    for i in range(60):  # then one every 10 s, to 20 min
        now[0] = 600.0 + 10.0 * (i + 1)
        disp.advance(row(i + 1))
    assert lines[-1] == "handopt: 61/400 pairs, 15 % of the work, in 20 min; about 56 min left"
