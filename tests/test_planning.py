"""How a sweep plans its work: tasks (finger groups, fractal pairs), their order by
estimated cost, and how many local workers it starts."""
from pathlib import Path

from handopt.config import load_config, load_config_text
from handopt.sweep.sampling import sample_designs

ROOT = Path(__file__).resolve().parents[1]
FRACTAL = ROOT / "configs" / "fractal.yaml"


def test_tasks_cover_every_pair_once_longest_first():
    from handopt.sweep.planning import plan_tasks

    ds = sample_designs(load_config(ROOT / "configs" / "modelw.yaml"))
    keys = ["T1", "T9"]
    done = {(ds[7].design_id, "T1"), (ds[3000].design_id, "T9")}
    tasks, skipped = plan_tasks(ds, keys, done)
    pairs = [(d.design_id, k) for group, ks in tasks for d in group for k in ks]
    assert skipped == 2 and len(pairs) == len(set(pairs)) == 2 * len(ds) - 2
    assert set(pairs).isdisjoint(done)
    joints = [len(group[0].topology) for group, _ in tasks]
    assert joints == sorted(joints, reverse=True) and joints[0] == 3 and joints[-1] == 1
    assert all(len({(d.topology,) + tuple(v for n, v in sorted(d.params.items()) if n != "palm")
                    for d in group}) == 1 for group, _ in tasks)  # a task is one finger geometry


def _pairs(tasks):
    return [(d.design_id, k) for group, ks in tasks for d in group for k in ks]


def _depths(tasks):
    return [int(group[0].params["n"]) for group, _ in tasks]


def test_few_fractal_designs_run_a_task_per_pair_deepest_first():
    """Four fractal designs on two workers: a task per (design, object), so that the
    depth-4 design's pairs (twenty times a depth-1 design's) spread over both workers."""
    from handopt.sweep.cost import object_orientations, task_cost
    from handopt.sweep.planning import plan_tasks
    from handopt.sweep.tasks import resolve_objects

    cfg = load_config(FRACTAL)
    ds = sample_designs(cfg)
    keys = [o.key for o in cfg.objects]
    deep = next(d for d in ds if d.params["n"] == 4)
    done = {(deep.design_id, "T3"), (next(d for d in ds if d.params["n"] == 1).design_id, "T10")}
    tasks, skipped = plan_tasks(ds, keys, done, jobs=2)
    pairs = _pairs(tasks)
    assert skipped == 2 and len(pairs) == len(set(pairs)) == 4 * 10 - 2 and set(pairs).isdisjoint(done)
    assert all(len(group) == 1 and len(ks) == 1 for group, ks in tasks)
    assert _depths(tasks) == [4] * 9 + [3] * 10 + [2] * 10 + [1] * 9  # objects alike: deepest first
    assert [ks[0] for _, ks in tasks[:9]] == [k for k in keys if k != "T3"]  # a stable sort
    # with the objects' orientation counts (as a sweep plans): by estimated cost, which
    # follows the orientations too, so a depth-3 pair on the L outweighs a depth-4 one on a disc
    counts = object_orientations(resolve_objects(cfg), cfg.resolution.angle_step)
    tasks, _ = plan_tasks(ds, keys, done, jobs=2, orientation_counts=counts)
    assert set(_pairs(tasks)) == set(pairs)
    costs = [task_cost(g, ks, counts) for g, ks in tasks]
    assert costs == sorted(costs, reverse=True)
    assert [(g[0].params["n"], ks[0]) for g, ks in tasks[:2]] == [(4, "T9"), (4, "T10")]  # 24 orientations
    order = [(g[0].params["n"], ks[0]) for g, ks in tasks]
    assert order.index((3, "T9")) < order.index((4, "T1"))
    # one worker has nothing to balance: a task per design, deepest first
    tasks, _ = plan_tasks(ds, keys, done, jobs=1)
    assert set(_pairs(tasks)) == set(pairs) and _depths(tasks) == [4, 3, 2, 1]


def test_many_fractal_designs_run_a_task_per_design():
    """From 8 fractal designs per worker on, a task per design: splitting would only
    multiply the part files. The count is of the designs left to run."""
    from handopt.sweep.planning import SPLIT_PER_WORKER as FRACTAL_SPLIT_PER_WORKER
    from handopt.sweep.planning import plan_tasks

    text = FRACTAL.read_text().replace("d_w: {values: [40 mm]}", "d_w: {values: [30 mm, 40 mm, 50 mm, 60 mm]}")
    cfg = load_config_text(text, str(FRACTAL))
    ds = sample_designs(cfg)
    keys = [o.key for o in cfg.objects]
    assert len(ds) == 16 == 2 * FRACTAL_SPLIT_PER_WORKER
    done = {(ds[5].design_id, "T1"), (ds[9].design_id, "T7")}
    tasks, skipped = plan_tasks(ds, keys, done, jobs=2)
    pairs = _pairs(tasks)
    assert skipped == 2 and len(pairs) == len(set(pairs)) == 160 - 2 and set(pairs).isdisjoint(done)
    assert sorted(d.design_id for group, _ in tasks for d in group) == sorted(d.design_id for d in ds)
    assert dict((g[0].design_id, len(ks)) for g, ks in tasks)[ds[5].design_id] == 9
    assert _depths(tasks) == [4] * 4 + [3] * 4 + [2] * 4 + [1] * 4
    # three workers, or one design fully done: fewer designs than 8 per worker
    assert len(plan_tasks(ds, keys, done, jobs=3)[0]) == 160 - 2
    all_done = done | {(ds[0].design_id, k) for k in keys}
    tasks, skipped = plan_tasks(ds, keys, all_done, jobs=2)
    assert skipped == 12 and len(tasks) == len(set(_pairs(tasks))) == 150 - 2


def test_mixed_tasks_interleave_by_cost_and_keep_the_serial_order():
    """With both families, serial tasks keep the order they have alone (by joint count)
    and fractal ones theirs (by estimated cost), merged by estimated cost."""
    from itertools import groupby

    from handopt.sweep.cost import object_orientations
    from handopt.sweep.planning import plan_tasks
    from handopt.sweep.tasks import resolve_objects
    from handopt.sweep.tasks import task_groups as finger_groups

    cfg = load_config(ROOT / "configs" / "modelw.yaml")
    by_joints = {}
    for g in finger_groups(sample_designs(cfg)):
        by_joints.setdefault(len(g[0].topology), []).append(g)
    serial = [d for j in (1, 3, 2) for g in by_joints[j][::37] for d in g]
    fractal = sample_designs(load_config(FRACTAL))
    keys = [o.key for o in cfg.objects]
    counts = object_orientations(resolve_objects(cfg), cfg.resolution.angle_step)
    tasks, _ = plan_tasks(serial + fractal, keys, set(), 2, counts)
    assert [t for t in tasks if t[0][0].family == "serial"] == plan_tasks(serial, keys, set(), 2, counts)[0]
    assert [t for t in tasks if t[0][0].family == "fractal"] == plan_tasks(fractal, keys, set(), 2, counts)[0]
    # a three-joint group (~50 s) outweighs everything, a two-joint group (~6 s) a depth-4
    # pair on the L or the T (24 orientations, ~3 s), which outweighs a one-joint group
    # (~2.6 s); those outweigh the rest
    kind = lambda t: f"{len(t[0][0].topology)}j" if t[0][0].family == "serial" else \
        f"{t[0][0].topology}:{t[1][0]}"  # noqa: E731
    assert [k for k, _ in groupby(tasks, kind)][:5] == ["3j", "2j", "n4:T9", "n4:T10", "1j"]
    assert all(t[0][0].family == "fractal" for t in tasks[len(serial) // 5 + 2:])


def test_local_workers_are_capped_by_the_tasks_and_warned_above_the_cores(monkeypatch):
    """-j 1000 on a two-task sweep started 1000 workers (nothing evaluated in two minutes)."""
    from handopt.sweep import runner

    monkeypatch.setattr(runner.os, "cpu_count", lambda: 2)
    said = []
    assert runner._loky_workers(1000, 2, 2 ** 28, said.append) == 2 and not said
    assert runner._loky_workers(-1, 50, 2 ** 28, said.append) == 2 and not said
    assert runner._loky_workers(1, 0, 2 ** 28, said.append) == 1 and not said
    assert runner._loky_workers(8, 50, 2 ** 28, said.append) == 8
    assert len(said) == 1 and "-j 8 starts 8 worker processes on 2 cores" in said[0] and "256 MiB" in said[0]
