"""A first run says that it compiles (and compiles once, before the workers start), and
a finished sweep leaves no worker behind for a late signal to find."""
from __future__ import annotations

import functools
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import BaseModel, ConfigDict

from handopt.config import Families, load_config, load_config_text
from handopt.families.base import Design, Family, design_id
from handopt.families.registry import register, unregister
from handopt.jit import kernels_cached
from handopt.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]


def test_kernels_cached_tells_a_cold_cache_from_a_warm_one(tmp_path, monkeypatch):
    src = tmp_path / "coldmod.py"
    src.write_text("from handopt.jit import kernel\n\n\n@kernel\ndef twice(x):\n    return 2 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = importlib.util.spec_from_file_location("coldmod", src)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["coldmod"] = mod
    spec.loader.exec_module(mod)
    try:
        assert kernels_cached([mod]) is False  # never compiled
        assert mod.twice(21) == 42  # compiles, and writes the cache beside the source
        assert kernels_cached([mod]) is True
    finally:
        sys.modules.pop("coldmod", None)


class _ColdFamily(Family):
    """One design, one metric; its kernels are 'not cached' until warmed up."""

    name = "cold"
    param_columns = ("size",)
    metrics = ("score",)
    default_metric = "score"
    topology_order = ("box",)

    def __init__(self):
        self.events = []

    def sample(self, cfg, block):
        model = {**cfg.model_settings(), "family": self.name}
        return [Design(design_id(self.name, "box", {"size": s}, model), self.name, "box", {"size": s})
                for s in (0.01, 0.02)]

    def settings(self, cfg):
        return {}

    def kernels_cached(self):
        return "warm_up" in self.events

    def warm_up(self, cfg, objects):
        self.events.append("warm_up")

    def evaluate(self, designs, shape, settings, prepared=None):
        self.events.append("evaluate")
        return [{"score": d.params["size"], "valid": True} for d in designs]


class _Block(BaseModel):
    model_config = ConfigDict(frozen=True)


def test_a_cold_cache_is_announced_and_compiled_before_any_task(tmp_path):
    fam = register(_ColdFamily())
    try:
        base = load_config_text("objects: [T1]\nfamilies: {fractal: {}}\n", "<cold>")
        cfg = base.model_copy(update={"families": Families(cold=_Block())})
        lines = []
        s = run_sweep(cfg, tmp_path / "a.parquet", jobs=1, progress=False, log=lines.append)
        assert s.done == 2
        assert fam.events[0] == "warm_up" and fam.events.count("warm_up") == 1
        first = [i for i, m in enumerate(lines) if "compiling kernels (first run only" in m]
        done = [i for i, m in enumerate(lines) if "kernels compiled in" in m]
        assert len(first) == 1 and len(done) == 1 and first[0] < done[0]
        # the cache is warm now: a second sweep says nothing about compiling
        lines.clear()
        run_sweep(cfg, tmp_path / "b.parquet", jobs=1, progress=False, log=lines.append)
        assert not any("compil" in m for m in lines) and fam.events.count("warm_up") == 1
    finally:
        unregister("cold")


class _HeadStartFamily(_ColdFamily):
    name = "headstart"

    def __init__(self, marker):
        super().__init__()
        self.marker = marker

    def head_starts(self):
        return (functools.partial(Path.touch, self.marker),)


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_first_run_gives_head_starts_to_helper_processes_only_with_jobs_to_spare(tmp_path, monkeypatch, jobs):
    from handopt.sweep import runner

    monkeypatch.setattr(runner, "usable_cores", lambda: 2)
    marker = tmp_path / "helper-ran"
    fam = register(_HeadStartFamily(marker))
    try:
        base = load_config_text("objects: [T1]\nfamilies: {fractal: {}}\n", "<cold>")
        cfg = base.model_copy(update={"families": Families(headstart=_Block())})
        lines = []
        runner._compile_first(cfg, {}, lines.append, jobs)
        assert fam.events == ["warm_up"] and len(lines) == 2
        assert marker.exists() == (jobs == 2)  # and waited for: it has finished by now
    finally:
        unregister("headstart")


_SIGNATURES = r"""
import importlib, json, pkgutil
from numba.core.registry import CPUDispatcher
from handopt.config import load_config
from handopt.families.serial import kernels
from handopt.families.serial.family import SerialFamily
from handopt.sweep.tasks import resolve_objects
mods = [importlib.import_module(f"handopt.families.serial.kernels.{m.name}")
        for m in pkgutil.iter_modules(kernels.__path__)]
def sigs():
    return {f"{m.__name__}.{n}": sorted(map(str, o.signatures)) for m in mods for n, o in vars(m).items()
            if isinstance(o, CPUDispatcher) and o.py_func.__module__ == m.__name__}
before = sigs()
for start in SerialFamily().head_starts():
    start()
mid = sigs()
cfg = load_config("configs/smoke.yaml")
SerialFamily().warm_up(cfg, resolve_objects(cfg))
print(json.dumps([before, mid, sigs()]))
"""


def test_the_serial_head_starts_compile_the_signatures_the_warm_up_calls():
    """A head start's signature that drifted from its call site would compile a kernel
    nobody calls and leave the first run as slow as without it; the warm-up would then
    add the signature it does call."""
    out = subprocess.run([sys.executable, "-c", _SIGNATURES], cwd=ROOT, capture_output=True, text=True, check=True)
    before, mid, after = json.loads(out.stdout.strip().splitlines()[-1])
    started = {k for k in mid if set(mid[k]) - set(before[k])}
    roots = {k for k in started if k.rsplit(".", 1)[1] in {"caged_and_rest_states", "walk_ends", "scc_windings",
                                                           "score_sets"}}
    assert len(roots) == 4, started
    for k in roots:  # (their callees' signatures depend on the caller, as numba types literals)
        assert after[k] == mid[k], k


def test_a_finished_sweep_leaves_no_worker_processes(tmp_path):
    """A signal after the summary found loky's reusable workers still alive: the process
    died by the signal and loky's resource tracker warned of leaked semaphores."""
    psutil = pytest.importorskip("psutil")
    cfg = load_config(ROOT / "tests" / "data" / "tiny_one_palm.yaml")
    s = run_sweep(cfg, tmp_path / "r.parquet", jobs=2, progress=False)
    assert s.done > 0 and s.errors == 0
    alive = [p for p in psutil.Process().children(recursive=True)
             if p.is_running() and p.status() != psutil.STATUS_ZOMBIE and "loky" in " ".join(p.cmdline())
             and "resource_tracker" not in " ".join(p.cmdline())]
    assert alive == []


def test_a_stratified_sample_sees_every_topology_whole_groups_and_is_seeded():
    import collections

    from handopt.sweep.sampling import sample_designs, stratified_sample
    from handopt.sweep.tasks import task_groups

    ds = sample_designs(load_config(ROOT / "configs" / "modelw.yaml"))
    s = stratified_sample(ds, 200, seed=0)
    by_topo = collections.Counter(d.topology for d in s)
    assert len(by_topo) == 14 and abs(len(s) - 200) <= 14 * 5
    # more of the topologies the study samples more of (three joints: 1.5x two joints)
    assert by_topo["RRR"] > by_topo["RR"] > by_topo["R"]
    chosen = {d.design_id for d in s}
    assert all(all(d.design_id in chosen for d in g) or not any(d.design_id in chosen for d in g)
               for g in task_groups(ds))  # whole finger groups
    order = {d.design_id: i for i, d in enumerate(ds)}
    assert [order[d.design_id] for d in s] == sorted(order[d.design_id] for d in s)
    assert stratified_sample(ds, 200, seed=0) == s and stratified_sample(ds, 200, seed=1) != s
    assert stratified_sample(ds[:30], 1000, seed=0) == ds[:30]


def test_sweep_sample_runs_a_seeded_sample_of_every_topology(tmp_path):
    from click.testing import CliRunner

    from handopt.cli import main
    from handopt.sweep.results import read_results

    cfg = ROOT / "tests" / "data" / "tiny.yaml"  # R, RR, RRR; one geometry each on two palms
    out = tmp_path / "s.parquet"
    r = CliRunner().invoke(main, ["sweep", str(cfg), "-o", str(out), "--sample", "3", "-j", "1", "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "--sample 3: 6 of 6 designs, whole finger groups from 3 of 3 topologies" in r.output
    df = read_results(out)
    assert set(df["topology"]) == {"R", "RR", "RRR"}  # every topology, not the first three designs
    assert df.groupby("topology")["design_id"].nunique().tolist() == [2, 2, 2]  # whole palm groups
    r = CliRunner().invoke(main, ["sweep", str(cfg), "-o", str(out), "--sample", "3", "--limit", "2"])
    assert r.exit_code == 2 and "give --sample or --limit, not both" in r.output


def test_serial_cache_check_names_every_kernel_module():
    """The sweep's "first run" check must look at every module of serial/kernels (a module
    left out would compile on the workers, unannounced; a stale name would fail the sweep)."""
    import inspect
    from pathlib import Path

    from handopt.families.serial import kernels
    from handopt.families.serial.family import SerialFamily

    src = inspect.getsource(SerialFamily.kernels_cached)
    for f in Path(kernels.__file__).parent.glob("*.py"):
        if f.stem != "__init__":
            assert f'"{f.stem}"' in src, f.stem
    SerialFamily().kernels_cached()  # every name imports
