"""The family seam: a third family, registered from outside, sweeps and ranks with no
change to the sweep, rank or cli code; result columns are each family's own."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.dataset as pds
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from pydantic import BaseModel, ConfigDict

from handopt.cli import main
from handopt.config import Families, load_config, load_config_text
from handopt.families.base import Design, Family, design_id
from handopt.families.registry import FAMILIES, register, unregister
from handopt.sweep.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]


class ToyBlock(BaseModel):
    """The toy family's config block: the sizes and tooth counts it crosses."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    sizes: tuple[float, ...] = (0.01, 0.03, 0.02)
    teeth: tuple[int, ...] = (1, 2)


class ToyFamily(Family):
    """A trivial hand: its score on an object is size × teeth × L × the setting's gain,
    and it fails on purpose on T2 for 3 teeth (none here), so every value is known."""

    name = "toy"
    revision = 7
    param_columns = ("size", "teeth")
    integer_columns = frozenset({"teeth"})
    metrics = ("grip", "reach")
    default_metric = "grip"
    summary_metrics = ("grip",)
    topology_order = ("paddle",)

    def sample(self, cfg, block):
        model = {**cfg.model_settings(), "family": self.name}
        out = []
        for s in block.sizes:
            for t in block.teeth:
                params = {"size": s, "teeth": float(t)}
                out.append(Design(design_id(self.name, "paddle", params, model), self.name, "paddle", params))
        return out

    def settings(self, cfg):
        return {"gain": 2.0}

    def evaluate(self, designs, shape, settings, prepared=None):
        return [{"grip": d.params["size"] * d.params["teeth"] * float(shape.L) * settings["gain"],
                 "reach": d.params["size"], "valid": True} for d in designs]


@pytest.fixture
def toy():
    fam = register(ToyFamily())
    try:
        yield fam
    finally:
        unregister("toy")


def _toy_config():
    base = load_config_text("objects: [T1, T3]\nfamilies: {fractal: {}}\n", "<toy>")
    return base.model_copy(update={"families": Families(toy=ToyBlock())})


def test_a_registered_family_sweeps_and_ranks(tmp_path, toy):
    cfg = _toy_config()
    out = tmp_path / "toy.parquet"
    s = run_sweep(cfg, out, jobs=1, progress=False)
    assert (s.done, s.errors) == (12, 0)  # 3 sizes x 2 tooth counts x 2 objects
    manifest = json.loads((out / "_manifest.json").read_text())
    assert manifest["model_revision"] == {"toy": 7}
    # the dataset holds the toy family's columns only, teeth as integers
    schema = pq.read_schema(next(out.glob("part-*.parquet")))
    assert schema.names == ["design_id", "family", "topology", "size", "teeth", "object", "grip", "reach",
                            "valid", "error", "eval_seconds"]
    assert str(schema.field("teeth").type) == "int64"
    df = pd.read_parquet(out)
    assert df["teeth"].dtype.kind == "i" and len(df) == 12
    from handopt.objects import builtin

    L = {k: float(builtin(k).L) for k in ("T1", "T3")}
    for _, r in df.iterrows():
        assert r["grip"] == pytest.approx(r["size"] * r["teeth"] * L[r["object"]] * 2.0, rel=1e-12)
    # a resume finds everything done
    assert run_sweep(cfg, out, jobs=1, progress=False).skipped == 12
    # rank, through the command line, by the family's own default metric
    r = CliRunner().invoke(main, ["rank", str(out), "--format", "json"])
    assert r.exit_code == 0, r.output
    ranked = json.loads(r.output)
    assert [d["family"] for d in ranked] == ["toy"] * 6
    grips = [d["grip"] for d in ranked]
    assert grips == sorted(grips, reverse=True)
    best = ranked[0]
    assert (best["size"], best["teeth"]) == (0.03, 2)
    assert best["grip"] == pytest.approx(0.03 * 2 * 2.0 * (L["T1"] + L["T3"]) / 2, rel=1e-12)
    r = CliRunner().invoke(main, ["rank", str(out), "--family", "toy", "--pareto", "grip,reach", "--top", "2"])
    assert r.exit_code == 0 and "# toy family, ranked by grip" in r.output, r.output
    r = CliRunner().invoke(main, ["rank", str(out), "--family", "nope"])
    assert r.exit_code == 2 and "expected one of serial, fractal, toy" in r.output


def test_serial_results_have_no_fractal_columns_and_a_mixed_dataset_reads_whole(tmp_path):
    serial = load_config(ROOT / "tests" / "data" / "tiny.yaml")
    out = tmp_path / "s.parquet"
    run_sweep(serial, out, jobs=1, limit=1, progress=False)
    cols = pq.read_schema(next(out.glob("part-*.parquet"))).names
    assert "n" not in cols and "stable_fraction" not in cols and "manipulability" in cols and "d_3" in cols
    # both families: every part has the union of the columns, so readers see one table
    text = (ROOT / "tests" / "data" / "tiny.yaml").read_text()
    mixed = load_config_text(text.replace("families:", "families:\n  fractal: {n: {values: [1]}}"), "<mixed>")
    out = tmp_path / "m.parquet"
    s = run_sweep(mixed, out, jobs=1, select=lambda ds: [ds[0], ds[-1]], progress=False)
    assert s.done == 2 * len(mixed.objects)
    df = pd.read_parquet(out)
    table = pds.dataset(out, format="parquet").to_table()
    assert table.num_rows == len(df) == s.done
    assert set(df["family"]) == {"serial", "fractal"}
    fr = df[df["family"] == "fractal"]
    assert (fr["n"] == 1).all() and fr["palm"].isna().all() and fr["stable_fraction"].notna().all()
    assert df[df["family"] == "serial"]["n"].isna().all()


def test_version_names_each_family_model_revision_and_python_m_works():
    r = subprocess.run([sys.executable, "-m", "handopt", "--version"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    revs = ", ".join(f"{f.name} model revision {f.revision}" for f in FAMILIES.values())
    assert r.stdout.strip().endswith(f"({revs})") and r.stdout.startswith("handopt ")
    r = subprocess.run([sys.executable, "-m", "handopt", "rank", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "Usage: handopt rank" in r.stdout


def test_no_family_name_is_compared_outside_families():
    """Family dispatch goes through the registry: outside ``families/`` (and the config
    reader, which declares the YAML blocks) no code compares with a family's name."""
    src = ROOT / "src" / "handopt"
    offenders = []
    for p in src.rglob("*.py"):
        rel = p.relative_to(src).as_posix()
        if rel.startswith("families/") or rel.startswith("config/"):
            continue
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if any(f'"{name}"' in line or f"'{name}'" in line for name in ("serial", "fractal")):
                offenders.append(f"{rel}:{i}: {line.strip()}")
    assert offenders == []


def test_a_plugin_that_cannot_be_imported_is_one_line_exit_2():
    import os

    env = dict(os.environ, HANDOPT_PLUGINS="handopt_no_such_plugin")
    r = subprocess.run([sys.executable, "-m", "handopt", "rank", "x.parquet"], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == ("handopt: error: HANDOPT_PLUGINS: cannot import plugin 'handopt_no_such_plugin' "
                                "(ModuleNotFoundError: No module named 'handopt_no_such_plugin')")
