"""Speed figures of the serial evaluator (the "fast" issue's benchmark).

Prints, on a fixed seeded sample of Model W (design, object) pairs covering all 14
topologies and all 10 objects at the config's resolution (the default one unless ``--config``):

- the numba compile time, measured separately in a fresh process with an empty cache;
- mean and median seconds per pair split into phases (finger model, free sets and energy
  tables, wrench fields, caging, hulls and scores, Parquet I/O);
- the energy tables' own anatomy on the same sample: the collision tests alone, and the
  tables with 30 (the default), 5 and 1 boundary iterations, which split the table time
  into boundary refinement (regula falsi), boundary isolation (predicate bisection steps
  2–5) and the rest (collisions, component searches, transforms, one predicate step);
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
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from handopt.families.serial.kernels.scoring import _wrenches
from handopt.families.serial.kernels.collide import _collide, _live_prefixes, _prepare, _reachable
from handopt.families.serial.kernels.gridgraph import _neighbours

ROOT = Path(__file__).resolve().parents[1]

_COMPILE_SNIPPET = """
import math, time
t0 = time.perf_counter()
from handopt.families.serial.evaluate import evaluate_serial, evaluate_serial_group
from handopt.config import Constants
from handopt.families.serial.design import SerialDesign
from handopt.config import Resolution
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


def compile_time() -> tuple[float, float, float]:
    """(import s, first calls s, same calls again s) in a fresh process with no numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, capture_output=True,
                             text=True, check=True).stdout.split()
        cold = [float(v) for v in out]
        warm = [float(v) for v in subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env,
                                                 capture_output=True, text=True, check=True).stdout.split()]
    return cold, warm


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


@njit(error_model="numpy")  # as handopt.jit.kernel compiles, but not cached (benchmark-only)
def _all_test_wrenches(E, feas, ti, tj, tt, hx, hy, ht, inv_L, D):
    """The wrenches of every command at every test pose, as the scoring pass computes them
    (into one reused buffer: this only times the wrench phase)."""
    W = np.empty((E.shape[0], D))
    ok = np.empty(E.shape[0], np.bool_)
    n = 0
    for p in range(ti.shape[0]):
        if feas[ti[p], tj[p], tt[p]]:
            _wrenches(E, feas, ti[p], tj[p], tt[p], hx, hy, ht, inv_L, D, W, ok)
            n += ok.sum()
    return n


def phases(design, key, st, group, tmpdir, n_objects) -> dict:
    """Time one pair phase by phase, as the sweep computes it: the finger tables of the
    pair's finger group (``group``: its palm widths; the group's table time is split evenly
    over its designs), then this design's field scored by the fast path (caging flood;
    wrenches at the test poses; hulls and scores = the scoring pass minus its wrench part),
    then its share of writing a part file. The sweep writes one part per task, a finger
    group on every object (``len(group) · n_objects`` rows), so the benchmark writes a
    part of that many copies of the row and counts 1/rows of the time. The finger models
    and sampled commands do not depend on the object, and the sweep makes them once per
    task, so a pair's share of them is 1/rows as well."""
    from handopt.families.serial.evaluate import _commands
    from handopt.families.serial.kernels import scoring as fs
    from handopt.families.serial.metrics import aggregate_arrays
    from handopt.families.serial.grids import pose_grid
    from handopt.families.serial.fields import finger_model
    from handopt.families.serial.tables import iter_shared_hand_fields
    from handopt.objects import builtin
    from handopt.sweep.sampling import serial_design_from_params
    from handopt.sweep.store import SCHEMA, ResultStore

    res, const = st.resolution, st.constants
    shape = builtin(key)
    t = [time.perf_counter()]
    fms = [finger_model(serial_design_from_params(d.topology, d.params), const, res.joint_samples) for d in group]
    live = [i for i, fm in enumerate(fms) if fm.valid]
    cmds = [_commands(fms[i], res, st.seed, group[i].design_id) for i in live]
    t.append(time.perf_counter())
    me = [d.design_id for d in group].index(design.design_id)
    if not fms[me].valid:
        return {"valid": False}
    grid = pose_grid(res, shape.symmetry_order)
    fields = list(iter_shared_hand_fields([fms[i] for i in live], shape, grid, cmds, const, res, parts=False))
    field = fields[live.index(me)]
    t.append(time.perf_counter())
    share = 1.0 / len(group)
    E, feas = field.E, field.feasible
    C, nx, ny, nt = E.shape
    mask = np.broadcast_to(grid.test[:, :, None], grid.shape)
    ti, tj, tt = (a.astype(np.int64) for a in np.nonzero(mask))
    hx, hy, ht = (float(v) for v in grid.steps)
    D, inv_L = (2 if shape.symmetry_order == 0 else 3), 1.0 / float(shape.L)
    caged = fs._caged_at(E.reshape(C, -1), feas.ravel(), nx, ny, nt, (ti * ny + tj) * nt + tt, const.eps_cage)
    t.append(time.perf_counter())
    _all_test_wrenches(E, feas, ti, tj, tt, hx, hy, ht, inv_L, D)
    t.append(time.perf_counter())
    r, rc, cg, fe, _ = fs._score_poses(E, feas, ti, tj, tt, hx, hy, ht, inv_L, D, caged, fs.REL_TOL)
    metrics = aggregate_arrays(r, rc, cg, fe)
    t.append(time.perf_counter())
    row = design.row()
    row.update(object=key, valid=True, error="", eval_seconds=t[-1] - t[0], **metrics)
    store = ResultStore(tmpdir)
    store.path.mkdir(exist_ok=True)
    n_rows = len(group) * n_objects
    store.write_part([{**{f.name: None for f in SCHEMA}, **row}] * n_rows)
    t.append(time.perf_counter())
    d = np.diff(t)
    out = {"finger_model": d[0] / n_rows, "energy_tables": d[1] * share, "caging": d[2], "wrenches": d[3],
           "hulls_scores": d[4] - d[3], "io": d[5] / n_rows}
    out["total"] = sum(out.values())
    out["group_tables"] = d[1]
    out["valid"] = True
    return out


@njit(error_model="numpy")  # as handopt.jit.kernel compiles, but not cached (benchmark-only)
def _collisions_only(types, d, phi, gvals, w, adms, opens, circ, ell, cap, verts, offs, L, r_link, palm, poses,
                     rowmap, cmd_nodes, cmd_off, out_off, iters, bisect_all):
    """The collision tests of :func:`handopt.families.serial.kernels.freeset.finger_energy_tables` alone, on
    its own arguments: every wanted pose's :func:`_collide` pass. Returns (wanted poses,
    poses touching a reachable node)."""
    k = types.shape[0]
    n = gvals.shape[1]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    nb = _neighbours(n, k, N, stride)
    live = _live_prefixes(_reachable(adms, opens, nb, N), k, n, N, stride)
    wanted = 0
    touched = 0
    for p in range(poses.shape[0]):
        if rowmap[:, p].max() < 0:
            continue
        wanted += 1
        far = _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, poses[p, 0], poses[p, 1],
                       math.cos(poses[p, 2]), math.sin(poses[p, 2]), N, stride, segs, reach, total_reach, live,
                       status, col)
        if not far and col.any():
            touched += 1
    return wanted, touched


@contextlib.contextmanager
def capturing_kernel_calls(calls: list):
    """Record the arguments of every :func:`handopt.families.serial.kernels.freeset.finger_energy_tables`
    call the sweep's table path (:mod:`handopt.families.serial.tables`) makes meanwhile."""
    import handopt.families.serial.tables as shared

    kernel = shared.finger_energy_tables

    def capture(*a):
        calls.append(a)
        return kernel(*a)

    shared.finger_energy_tables = capture
    try:
        yield calls
    finally:
        shared.finger_energy_tables = kernel


def table_anatomy(calls, rounds: int = 3) -> dict:
    """Seconds of the captured kernel calls replayed (:func:`capturing_kernel_calls`, so
    exactly the calls a sweep makes): the collision tests alone, and the whole kernel with
    the calls' boundary iterations (30 by default), 5 and 1, each the best of ``rounds``."""
    from handopt.families.serial.kernels.freeset import finger_energy_tables

    it = int(calls[0][20])
    out = {"calls": len(calls), "iters": (it, min(5, it), 1)}
    _collisions_only(*calls[0])  # compile (not cached: a benchmark-only function)
    # single runs of these calls vary by ±30 % on a shared VM: interleaved rounds, best of each
    for _ in range(rounds):
        t0 = time.perf_counter()
        counts = [_collisions_only(*a) for a in calls]
        out["collisions"] = min(out.get("collisions", np.inf), time.perf_counter() - t0)
        for iters in out["iters"]:
            t0 = time.perf_counter()
            for a in calls:
                finger_energy_tables(*a[:20], iters, a[21])
            out[iters] = min(out.get(iters, np.inf), time.perf_counter() - t0)
    out["wanted"] = sum(c[0] for c in counts)
    out["touched"] = sum(c[1] for c in counts)
    return out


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


def _group_seconds(group, keys, st):
    from handopt.objects import builtin
    from handopt.sweep.tasks import evaluate_group_rows

    t0 = time.perf_counter()
    evaluate_group_rows(group, [(k, builtin(k)) for k in keys], st)
    # the worker's own peak: loky keeps its workers alive, so RUSAGE_CHILDREN never sees them
    return time.perf_counter() - t0, _peak_mib()


def sweep_tasks(cfg, per_topology: int, seed: int = 1):
    """The sweep's own tasks for a seeded sample: ``per_topology`` finger groups (5 palm
    widths sharing finger tables) of every topology, each on every object, longest first
    as the sweep dispatches them."""
    from handopt.sweep.runner import plan_tasks
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import finger_groups

    by_topo = {}
    for g in finger_groups(sample_designs(cfg)):
        by_topo.setdefault(g[0].topology, []).append(g)
    rng = np.random.default_rng(seed)
    chosen = [d for gs in by_topo.values() for i in rng.choice(len(gs), per_topology, replace=False) for d in gs[i]]
    tasks, _ = plan_tasks(chosen, [o.key for o in cfg.objects], set())
    return tasks


def throughput(tasks, st, jobs: int) -> tuple[float, list, float]:
    """(pairs per second, seconds per task, largest worker peak RSS MiB) running the sweep's group tasks on ``jobs`` workers."""
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    out = Parallel(n_jobs=jobs, backend="loky")(delayed(_group_seconds)(g, k, st) for g, k in tasks)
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
    st = settings_from_config(cfg)
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import finger_groups

    by_finger = {d.design_id: g for g in finger_groups(sample_designs(cfg)) for d in g}
    n_obj = len(cfg.objects)
    phases(*pairs[0], st, by_finger[pairs[0][0].design_id], tempfile.mkdtemp(), n_obj)  # warm the numba cache
    rows = []
    calls = []
    with tempfile.TemporaryDirectory() as tmp, capturing_kernel_calls(calls):
        for d, k in pairs:
            r = phases(d, k, st, by_finger[d.design_id], tmp, n_obj)
            r.update(topology=d.topology, object=k)
            rows.append(r)
    valid = [r for r in rows if r["valid"]]
    names = ["finger_model", "energy_tables", "caging", "wrenches", "hulls_scores", "io", "total"]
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
        full = an[it]
        print(f"\nenergy tables' anatomy ({an['calls']} kernel calls, those of the phases sample's tables; "
              f"{an['wanted']} wanted poses, {an['touched']} touching the finger; the kernel replayed "
              f"with {it} / {i5} / {i1} boundary iterations, best of 3 rounds: {an[it]:.2f} / {an[i5]:.2f} / "
              f"{an[i1]:.2f} s; the sample's table phase around these calls: {path:.2f} s):")
        for name, v in ((f"boundary refinement (regula falsi; {it} vs {i5} iterations)", an[it] - an[i5]),
                        (f"boundary isolation (predicate steps 2-{i5}; {i5} vs {i1})", an[i5] - an[i1]),
                        ("collision tests (alone)", an["collisions"]),
                        ("the rest: searches, transforms, step 1 (1 iteration less collisions)",
                         an[i1] - an["collisions"])):
            print(f"  {name:70s} {v:7.2f} s {v / full:6.1%}")
    per_topo = {t: np.mean([r["total"] for r in valid if r["topology"] == t] or [0.0]) for t in counts}
    study_1 = sum(counts[t] * len(cfg.objects) * per_topo[t] for t in counts)
    if not args.skip_throughput:
        tasks = sweep_tasks(cfg, args.tasks_per_topology)
        tp1, secs, rss1 = throughput(tasks, st, 1)
        tp2, _, rss2 = throughput(tasks, st, 2)
        n = sum(len(g) * len(k) for g, k in tasks)
        print(f"\nsweep tasks: {len(tasks)} finger groups ({args.tasks_per_topology} per topology; 5 palm widths "
              f"sharing finger tables) x every object, {n} pairs:")
        print(f"throughput: 1 worker {tp1:.3f} pairs/s, 2 workers {tp2:.3f} pairs/s, speed-up {tp2 / tp1:.2f}x")
        per_pair = {t: np.mean([s_ / (len(g) * len(k)) for (g, k), s_ in zip(tasks, secs) if g[0].topology == t]
                               or [0.0]) for t in counts}
        print("per topology, grouped (mean s per pair):", ", ".join(f"{t} {per_pair[t]:.2f}" for t in counts))
        study_1 = sum(counts[t] * len(cfg.objects) * per_pair[t] for t in counts)
    else:
        tp1 = tp2 = rss1 = rss2 = math.nan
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
