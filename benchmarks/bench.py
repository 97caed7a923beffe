"""Speed figures of the serial evaluator (the "fast" issue's benchmark).

Prints, on a fixed seeded sample of Model W (design, object) pairs covering all 14
topologies and all 10 objects at the config's resolution (the default one unless ``--config``):

- the numba compile time, measured separately in a fresh process with an empty cache;
- mean and median seconds per pair split into phases (finger model, free sets and energy
  tables, wrench fields, caging, hulls and scores, the manipulation graph, Parquet I/O);
- the energy tables' own anatomy on the same sample: the collision tests alone, and the
  tables with 30 (the default), 5 and 1 boundary iterations, which split the table time
  into boundary refinement (regula falsi), boundary isolation (predicate bisection steps
  2–5) and the rest (collisions, component searches, transforms, one predicate step);
  and the same split of the wrench-set kernel (every node's settled gradient at the
  test poses);
- throughput in pairs per second with 1 and 2 workers and the speed-up, on the sweep's own
  tasks (two seeded finger groups per topology, each on every object);
- peak RSS of this process and of its workers;
- the reference evaluator's time on small cases against the fast one's on identical
  inputs (the fast/reference speed ratio);
- a machine probe: a pure-Python loop, a memory copy and random memory reads, in one
  process and in two at once, to tell a machine that does not scale from code that does
  not (the 2-worker speed-up depends on both);
- a projection of the full study's wall time (6250 designs × 10 objects) for 1 and 2
  workers: each topology's mean seconds per pair in the throughput sample, weighted by
  its share of the study, divided by the measured 2-worker speed-up.

    python benchmarks/bench.py [--pairs 28] [--reference-cases 3] [--skip-compile] [--config C]

The compile time and the machine probe are in ``_bench_machine.py``, the tables' anatomy
in ``_bench_tables.py`` (helper modules beside this script).
"""
from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(HERE) not in sys.path:  # the helper modules beside this script (when imported, not run)
    sys.path.insert(0, str(HERE))

from _bench_machine import compile_time, machine_probe  # noqa: E402
from _bench_tables import capturing_kernel_calls, table_anatomy, wrench_set_anatomy  # noqa: E402


def sample_pairs(n_pairs: int, seed: int = 0, config=ROOT / "configs" / "modelw.yaml"):
    """Seeded pairs: topology i mod 14 (random design of it), object i mod 10."""
    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs

    cfg = load_config(config)
    designs = sample_designs(cfg)
    by_topo = {}
    for d in designs:
        by_topo.setdefault(d.topology, []).append(d)
    topos = list(by_topo)
    rng = np.random.default_rng(seed)
    pairs = []
    for i in range(n_pairs):
        pool = by_topo[topos[i % len(topos)]]
        pairs.append((pool[int(rng.integers(len(pool)))], f"T{i % 10 + 1}"))
    counts = {t: len(v) for t, v in by_topo.items()}
    return cfg, pairs, counts


def phases(design, key, st, group, tmpdir, n_objects) -> dict:
    """Time one pair phase by phase, as the sweep computes it: the finger tables of the
    pair's finger group (``group``: its palm widths; the group's table time is split evenly
    over its designs), then this design's field scored by the fast path (caging flood;
    wrenches at the test poses; hulls and scores = the scoring pass minus its wrench part),
    then its share of writing a part file. The sweep writes one part per task, a finger
    group on every object (``len(group) · n_objects`` rows), so the benchmark writes a
    part of that many copies of the row and counts 1/rows of the time. The finger models
    and sampled commands do not depend on the object, and the sweep makes them once per
    task, so a pair's share of them is 1/rows as well. The wrench phase is the wrench-set
    kernel's share of that call (the fingers' exact wrench sets, and every node's energy,
    at the feasible test poses), also split evenly over the group."""
    from handopt.families.base import result_row
    from handopt.families.registry import get
    from handopt.families.serial import tables
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.fields import finger_model
    from handopt.families.serial.grids import design_commands, pose_grid
    from handopt.families.serial.kernels import scoring as fs
    from handopt.families.serial.kernels.motion import caged_and_rest_states
    from handopt.families.serial.manipulation import manipulation_graph, manipulation_scores, power_grasps
    from handopt.families.serial.metrics import aggregate_arrays
    from handopt.families.serial.wrench_sets import pose_indices_of_tests
    from handopt.objects import builtin
    from handopt.sweep.store import ResultStore, results_schema

    res, const = st.resolution, st.constants
    shape = builtin(key)
    t = [time.perf_counter()]
    fms = [finger_model(design_from_params(d.topology, d.params), const, res.joint_samples) for d in group]
    live = [i for i, fm in enumerate(fms) if fm.valid]
    cmds = [design_commands(fms[i], res, st.seed, group[i].design_id) for i in live]
    t.append(time.perf_counter())
    me = [d.design_id for d in group].index(design.design_id)
    if not fms[me].valid:
        return {"valid": False}
    grid = pose_grid(res, shape.symmetry_order)
    kernel = tables.finger_gradient_sets
    in_sets = [0.0]

    def timed(*a):  # the wrench-set kernel's share of the shared tables' call
        t0 = time.perf_counter()
        out = kernel(*a)
        in_sets[0] += time.perf_counter() - t0
        return out

    tables.finger_gradient_sets = timed
    try:
        both = list(tables.iter_shared_hand_fields([fms[i] for i in live], shape, grid, cmds, const, res,
                                                   parts=False, with_sets=True))
    finally:
        tables.finger_gradient_sets = kernel
    field, ws = both[live.index(me)]
    t.append(time.perf_counter())
    share = 1.0 / len(group)
    E, feas = field.E, field.feasible
    C, nx, ny, nt = E.shape
    tidx = pose_indices_of_tests(grid)
    # the sweep's one flood per command: the caged flags and the manipulation graph's states
    caged, st_cmd, st_pose = caged_and_rest_states(np.ascontiguousarray(E.reshape(C, -1)),
                                                   np.ascontiguousarray(feas.ravel()), nx, ny, nt, tidx,
                                                   const.eps_cage, const.eps_move)
    t.append(time.perf_counter())
    r, rc, cg, fe, _ = fs.score_sets(feas.ravel()[tidx], ws.left, ws.off_left, ws.row_left, ws.right,
                                     ws.off_right, ws.row_right, caged, ws.left.shape[1], fs.REL_TOL, True)
    metrics = aggregate_arrays(r, rc, cg, fe)
    t.append(time.perf_counter())
    graph = manipulation_graph(E, feas, grid, lambda p: power_grasps(shape, group[me].params["palm"], const.r_link,
                                                                     grid, p), const.eps_cage, const.eps_move,
                               (st_cmd, st_pose))
    metrics.update(manipulation_scores(graph))
    t.append(time.perf_counter())
    row = result_row(design, get(design.family), key, metrics, True, "", t[-1] - t[0])
    store = ResultStore(tmpdir)
    store.path.mkdir(exist_ok=True)
    store.schema = results_schema([design.family])  # as ResultStore.open sets it for a serial-only sweep
    n_rows = len(group) * n_objects
    store.write_part([row] * n_rows)
    t.append(time.perf_counter())
    d = np.diff(t)
    out = {"finger_model": d[0] / n_rows, "energy_tables": (d[1] - in_sets[0]) * share, "caging": d[2],
           "wrenches": in_sets[0] * share, "hulls_scores": d[3], "manipulation": d[4], "io": d[5] / n_rows}
    out["total"] = sum(out.values())
    out["group_tables"] = d[1] - in_sets[0]
    out["valid"] = True
    return out




def _peak_mib() -> float:
    """This process's own peak RSS (MiB). Linux's ru_maxrss survives fork and exec, so a
    loky worker would report its parent's peak; VmHWM belongs to the current image."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _group_seconds(group, keys, settings):
    from handopt.objects import builtin
    from handopt.sweep.tasks import evaluate_task

    t0 = time.perf_counter()
    evaluate_task(group, [(k, builtin(k)) for k in keys], settings)
    # the worker's own peak: loky keeps its workers alive, so RUSAGE_CHILDREN never sees them
    return time.perf_counter() - t0, _peak_mib()


def sweep_tasks(cfg, per_topology: int, seed: int = 1):
    """The sweep's own tasks for a seeded sample: ``per_topology`` finger groups (5 palm
    widths sharing finger tables) of every topology, each on every object, longest first
    as the sweep dispatches them."""
    from handopt.sweep.planning import plan_tasks
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import task_groups

    by_topo = {}
    for g in task_groups(sample_designs(cfg)):
        by_topo.setdefault(g[0].topology, []).append(g)
    rng = np.random.default_rng(seed)
    chosen = [d for gs in by_topo.values() for i in rng.choice(len(gs), per_topology, replace=False) for d in gs[i]]
    tasks, _ = plan_tasks(chosen, [o.key for o in cfg.objects], set())
    return tasks


def throughput(tasks, settings, jobs: int) -> tuple[float, list, float]:
    """(pairs per second, seconds per task, largest worker peak RSS MiB) running the sweep's
    group tasks on ``jobs`` workers (``settings``: :func:`handopt.sweep.tasks.settings_from_config`)."""
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    out = Parallel(n_jobs=jobs, backend="loky")(delayed(_group_seconds)(g, k, settings) for g, k in tasks)
    wall = time.perf_counter() - t0
    return sum(len(g) * len(k) for g, k in tasks) / wall, [s_ for s_, _ in out], max(r for _, r in out)


def reference_ratio(n_cases: int):
    """(fast s, reference s) on the agreement tests' small random cases, identical inputs."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_reference_agreement import C, random_case  # the same seeded cases the tests use

    from handopt.families.serial.evaluate import evaluate_serial
    from handopt.testing.reference import reference_evaluate

    fast = ref = 0.0
    for seed in range(6, 6 + n_cases):  # three-joint topologies: the cases that cost
        design, obj, res = random_case(seed)
        evaluate_serial(design, obj, res, C, 3, f"case{seed}")  # warm
        t0 = time.perf_counter()
        evaluate_serial(design, obj, res, C, 3, f"case{seed}")
        fast += time.perf_counter() - t0
        t0 = time.perf_counter()
        reference_evaluate(design, obj, res, C, 3, f"case{seed}")
        ref += time.perf_counter() - t0
    return fast, ref


def _print_parts(an: dict, rest: list) -> None:
    """A kernel anatomy's lines (``table_anatomy`` / ``wrench_set_anatomy`` output): the
    boundary refinement and isolation from its replays, then ``rest`` (label, seconds),
    each with its share of the whole kernel."""
    it, i5, i1 = an["iters"]
    for name, v in [(f"boundary refinement (regula falsi; {it} vs {i5} iterations)", an[it] - an[i5]),
                    (f"boundary isolation (predicate steps 2-{i5}; {i5} vs {i1})", an[i5] - an[i1])] + rest:
        print(f"  {name:70s} {v:7.2f} s {v / an[it]:6.1%}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=28, help="sample size (pairs), covers 14 topologies x 10 objects")
    ap.add_argument("--reference-cases", type=int, default=3)
    ap.add_argument("--config", default=str(ROOT / "configs" / "modelw.yaml"),
                    help="a Model W-like config (all 14 topologies, 10 objects); default configs/modelw.yaml")
    ap.add_argument("--tasks-per-topology", type=int, default=2,
                    help="finger groups per topology in the throughput sample (each on every object)")
    ap.add_argument("--skip-compile", action="store_true")
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--skip-probe", action="store_true",
                    help="skip the machine probe (1 vs 2 processes: CPU loop, memory copy, random reads)")
    args = ap.parse_args(argv)

    from handopt.sweep.alloc import tune_allocator
    from handopt.sweep.tasks import settings_from_config

    tune_allocator()  # the phases run here as in a sweep worker
    print(f"# machine: {os.cpu_count()} cores; python {sys.version.split()[0]}")
    if not args.skip_probe:
        one, two = machine_probe(1)[0], machine_probe(2)
        print(f"machine probe, one process alone / each of two at once: pure-Python loop {one[0]:.2f} / "
              f"{two[0, 0]:.2f}, {two[1, 0]:.2f} s (2-process scaling {2 * one[0] / two[:, 0].max():.2f}x); "
              f"memory copy {one[1]:.1f} / {two[0, 1]:.1f}, {two[1, 1]:.1f} GB/s "
              f"({two[:, 1].sum() / one[1]:.2f}x); random reads {one[2]:.0f} / {two[0, 2]:.0f}, "
              f"{two[1, 2]:.0f} M/s ({two[:, 2].sum() / one[2]:.2f}x)")
    if not args.skip_compile:
        cold, warm = compile_time()
        print(f"numba compile (fresh process, empty cache): import {cold[0]:.2f} s, first calls {cold[1]:.2f} s "
              f"(repeat in-process {cold[2]:.3f} s) -> compile ~{cold[1] - cold[2]:.1f} s; "
              f"with the cache filled: first calls {warm[1]:.2f} s")
    cfg, pairs, counts = sample_pairs(args.pairs, config=args.config)
    settings = settings_from_config(cfg)
    st = settings["serial"]
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import task_groups

    by_finger = {d.design_id: g for g in task_groups(sample_designs(cfg)) for d in g}
    n_obj = len(cfg.objects)
    phases(*pairs[0], st, by_finger[pairs[0][0].design_id], tempfile.mkdtemp(), n_obj)  # warm the numba cache
    rows = []
    calls, gcalls = [], []
    with tempfile.TemporaryDirectory() as tmp, capturing_kernel_calls(calls, gcalls):
        for d, k in pairs:
            r = phases(d, k, st, by_finger[d.design_id], tmp, n_obj)
            r.update(topology=d.topology, object=k)
            rows.append(r)
    valid = [r for r in rows if r["valid"]]
    names = ["finger_model", "energy_tables", "caging", "wrenches", "hulls_scores", "manipulation", "io", "total"]
    rz = st.resolution
    label = ("default resolution" if rz == type(rz)() else
             f"resolution joint_samples={rz.joint_samples}, pose_step={rz.pose_step * 1e3:g} mm, "
             f"angle_step={math.degrees(rz.angle_step):g} deg, commands={rz.commands}")
    print(f"\nphases per (design, object), {label}, 1 worker, {len(valid)} valid of {len(rows)} pairs "
          "(finger model and commands: the pair's share of its task's; tables: of its finger group's):")
    print(f"{'phase':14s} {'mean s':>9s} {'median s':>9s} {'share':>6s}")
    tot = np.mean([r["total"] for r in valid])
    for n in names:
        v = [r[n] for r in valid]
        print(f"{n:14s} {np.mean(v):9.3f} {np.median(v):9.3f} {np.mean(v) / tot:6.1%}")
    print("\nper topology (mean s per pair):", ", ".join(
        f"{t} {np.mean([r['total'] for r in valid if r['topology'] == t]):.2f}" for t in counts
        if any(r["topology"] == t for r in valid)))
    if calls:
        an = table_anatomy(calls)
        path = sum(r["group_tables"] for r in valid)
        it, i5, i1 = an["iters"]
        print(f"\nenergy tables' anatomy ({an['calls']} kernel calls, those of the phases sample's tables; "
              f"{an['wanted']} wanted poses, {an['touched']} touching the finger; the kernel replayed "
              f"with {it} / {i5} / {i1} boundary iterations, best of 3 rounds: {an[it]:.2f} / {an[i5]:.2f} / "
              f"{an[i1]:.2f} s; the sample's table phase around these calls: {path:.2f} s):")
        _print_parts(an, [("collision tests (alone)", an["collisions"]),
                          ("the rest: searches, transforms, step 1 (1 iteration less collisions)",
                           an[i1] - an["collisions"])])
    if gcalls:
        an = wrench_set_anatomy(gcalls)
        it, i5, i1 = an["iters"]
        print(f"\nwrench-set kernel's anatomy ({an['calls']} kernel calls, the phases sample's; replayed with "
              f"{it} / {i5} / {i1} boundary iterations, best of 3 rounds: {an[it]:.2f} / {an[i5]:.2f} / "
              f"{an[i1]:.2f} s):")
        _print_parts(an, [("the rest: collisions, searches, step 1, transforms, gradients", an[i1])])
    per_topo = {t: np.mean([r["total"] for r in valid if r["topology"] == t] or [0.0]) for t in counts}
    study_1 = sum(counts[t] * len(cfg.objects) * per_topo[t] for t in counts)
    if not args.skip_throughput:
        tasks = sweep_tasks(cfg, args.tasks_per_topology)
        tp1, secs, _ = throughput(tasks, settings, 1)  # inline: its RSS is this process's
        tp2, _, rss2 = throughput(tasks, settings, 2)
        n = sum(len(g) * len(k) for g, k in tasks)
        print(f"\nsweep tasks: {len(tasks)} finger groups ({args.tasks_per_topology} per topology; 5 palm widths "
              f"sharing finger tables) x every object, {n} pairs:")
        print(f"throughput: 1 worker {tp1:.3f} pairs/s, 2 workers {tp2:.3f} pairs/s, speed-up {tp2 / tp1:.2f}x")
        per_pair = {t: np.mean([s_ / (len(g) * len(k)) for (g, k), s_ in zip(tasks, secs) if g[0].topology == t]
                               or [0.0]) for t in counts}
        print("per topology, grouped (mean s per pair):", ", ".join(f"{t} {per_pair[t]:.2f}" for t in counts))
        study_1 = sum(counts[t] * len(cfg.objects) * per_pair[t] for t in counts)
    else:
        tp1 = tp2 = rss2 = math.nan
    self_rss = _peak_mib()
    # the 1-worker run is in-process (joblib runs n_jobs=1 inline), so only the 2-worker
    # run's figure is a separate worker's
    print(f"peak RSS: this process {self_rss:.0f} MiB (phases sample and the 1-worker run), largest of the "
          f"2-worker run's workers {rss2:.0f} MiB (a sweep with -j 2 peaks near the parent's idle size plus "
          f"two such workers)")
    if args.reference_cases:
        fast, ref = reference_ratio(args.reference_cases)
        print(f"\nreference evaluator on {args.reference_cases} small cases: fast {fast:.3f} s, reference {ref:.2f} s, "
              f"fast/reference speed ratio {ref / fast:.0f}x")
    speed = tp2 / tp1 if tp1 == tp1 else 2.0
    print(f"\nprojection, full study ({sum(counts.values())} designs x {n_obj} objects, topology-weighted): "
          f"1 worker {study_1 / 3600:.2f} h, 2 workers {study_1 / speed / 3600:.2f} h")


if __name__ == "__main__":
    main()
