"""Tests for handopt.config: defaults and units, ParamSpec forms, hashing, the shipped
configs, object files named by a config (broken configs: test_config_errors.py)."""
from __future__ import annotations

import json
import math
import os
import types
from pathlib import Path

import pytest
from config_cases import SERIAL

from handopt.config import SERIAL_TOPOLOGIES, Config, ConfigError, ParamSpec, load_config, load_config_text

REPO = Path(__file__).resolve().parents[1]
DEG = math.pi / 180


# --------------------------------------------------------------------------- positive
def test_defaults():
    cfg = load_config_text(SERIAL)
    assert isinstance(cfg, Config) and cfg.name == "" and cfg.seed == 0
    assert [o.key for o in cfg.objects] == [f"T{i}" for i in range(1, 11)]
    r = cfg.resolution
    assert (r.joint_samples, r.pose_step, r.commands, r.boundary_iterations) == (12, 0.01, 256, 30)
    assert r.angle_step == pytest.approx(15 * DEG) and r.symmetric_fraction == 0.25
    assert r.pose_box.x == (-0.12, 0.12) and r.test_box.y == (0.0, 0.16)
    assert r.fractal_offsets == (-0.01, 0.0, 0.01)
    c = cfg.constants
    assert (c.r_link, c.stroke, c.torque, c.force, c.transmission, c.eps_cage) == \
        (0.005, 0.04, 0.1, 2.0, 1.0, 1e-3)
    assert c.theta_min == pytest.approx(-math.pi / 2) and c.theta_max == pytest.approx(math.pi / 2)
    s = cfg.families.serial
    assert s.topologies == SERIAL_TOPOLOGIES and len(SERIAL_TOPOLOGIES) == 14
    assert (s.sampler, s.count, s.allocation) == ("sobol", 100, "proportional")
    assert s.palm.discrete() == (0.08,)
    assert (s.d.kind, s.d.lo, s.d.hi) == ("range", 0.02, 0.06)
    assert cfg.families.fractal is None
    with pytest.raises(Exception):
        cfg.seed = 3  # frozen


def test_fractal_defaults():
    f = load_config_text("families:\n  fractal: {}\n").families.fractal
    assert f.sampler == "grid" and f.count is None and f.contact == "hertz"
    assert f.n.discrete() == (1, 2, 3, 4) and f.d_w.discrete() == (0.04,)
    assert f.k_c.discrete() == (1e6,) and f.theta_lim.discrete()[0] == pytest.approx(60 * DEG)
    assert f.opening_max == 0.3
    f = load_config_text("families:\n  fractal: {k_c: 1e5, n: {linspace: [2, 4, 3]}}\n"
                         ).families.fractal
    assert f.k_c.discrete() == (1e5,) and f.n.discrete() == (2, 3, 4)


def test_unit_conversion():
    text = ("resolution:\n  pose_step: 5 mm\n  angle_step: 30 deg\n"
            "constants:\n  stroke: 40 mm\n  theta_max: 15 deg\n  eps_cage: 2 mJ\n" + SERIAL +
            "    palm: 40 mm\n    phi_1: {range: [-45 deg, 45 deg]}\n")
    cfg = load_config_text(text)
    assert cfg.constants.stroke == pytest.approx(0.04)
    assert cfg.constants.theta_max == pytest.approx(15 * DEG)
    assert cfg.constants.eps_cage == pytest.approx(2e-3)
    assert cfg.resolution.pose_step == pytest.approx(0.005)
    assert cfg.resolution.angle_step == pytest.approx(math.pi / 6)
    s = cfg.families.serial
    assert s.palm.discrete() == (pytest.approx(0.04),)
    d0, phi0 = s.space_for(0)
    d1, phi1 = s.space_for(2)
    assert phi0.hi == pytest.approx(math.pi / 4) and phi1.hi == pytest.approx(math.pi / 2)
    assert d0 is s.d and d1 is s.d
    with pytest.raises(IndexError):
        s.space_for(3)


def test_topologies_canonical_order():
    s = load_config_text(SERIAL + "    topologies: [PPP, R, RRP]\n").families.serial
    assert s.topologies == ("R", "RRP", "PPP")


def test_builtin_names():
    cfg = load_config_text("objects: [square-50, T9]\n" + SERIAL)
    assert [o.key for o in cfg.objects] == ["T3", "T9"] and cfg.objects[0].path is None


def test_paramspec_forms_and_sample():
    text = (SERIAL + "    palm: {values: [40 mm, 60 mm, 80 mm]}\n"
            "    d: {linspace: [20 mm, 60 mm, 5]}\n    phi: 0.5\n"
            "    d_1: {range: [10 mm, 30 mm]}\n")
    s = load_config_text(text).families.serial
    assert s.palm.kind == "values" and s.palm.discrete() == pytest.approx((0.04, 0.06, 0.08))
    assert s.palm.sample(0.0) == pytest.approx(0.04) and s.palm.sample(0.5) == pytest.approx(0.06)
    assert s.palm.sample(0.999999) == pytest.approx(0.08)
    assert s.d.kind == "linspace" and s.d.discrete() == pytest.approx((0.02, 0.03, 0.04, 0.05, 0.06))
    assert s.d.values[-1] == 0.06 and (s.d.lo, s.d.hi) == (pytest.approx(0.02), 0.06)
    assert s.phi.kind == "values" and s.phi.discrete() == (0.5,)
    r = s.d_1
    assert r.kind == "range" and r.values == ()
    assert r.sample(0.0) == pytest.approx(0.01) and r.sample(0.5) == pytest.approx(0.02)
    with pytest.raises(ValueError):
        r.discrete()
    with pytest.raises(ValueError):
        r.sample(1.0)
    assert s.space_for(0)[0] is r and s.space_for(1)[0] is s.d
    one = ParamSpec(kind="linspace", values=(0.1,), lo=0.1, hi=0.1)
    assert one.sample(0.7) == 0.1


def test_hash_stable_and_sensitive():
    a = ("seed: 1\nconstants: {stroke: 40 mm, torque: 0.1}\n" + SERIAL +
         "    palm: {values: [70 mm]}\n")
    b = ("families:\n  serial:\n    palm: {values: [0.07]}\n    count: 100\n"
         "constants: {torque: 0.1, stroke: 0.04}\nseed: 1\n")
    ca, cb = load_config_text(a), load_config_text(b)
    assert ca.hash() == cb.hash() and len(ca.hash()) == 64
    assert ca.canonical() == cb.canonical()
    json.dumps(ca.canonical(), allow_nan=False)
    assert ca.model_settings() == cb.model_settings()
    assert set(ca.model_settings()) == {"resolution", "constants"}
    cc = load_config_text(a.replace("torque: 0.1", "torque: 0.2"))
    assert cc.hash() != ca.hash() and cc.model_settings() != ca.model_settings()
    cd = load_config_text(a.replace("seed: 1", "seed: 2"))
    assert cd.hash() != ca.hash() and cd.model_settings() == ca.model_settings()


def test_shipped_configs_load():
    w = load_config(REPO / "configs" / "modelw.yaml")
    s = w.families.serial
    assert s.topologies == SERIAL_TOPOLOGIES and (s.sampler, s.count) == ("sobol", 1250)
    assert s.allocation == "proportional" and w.seed == 1
    assert s.palm.discrete() == pytest.approx((0.04, 0.06, 0.08, 0.10, 0.12))
    assert (s.d.kind, s.d.lo, s.d.hi) == ("range", pytest.approx(0.02), pytest.approx(0.06))
    assert s.space_for(0)[1].hi == pytest.approx(math.pi / 4)
    assert s.space_for(1)[1].hi == pytest.approx(math.pi / 2)
    assert [o.key for o in w.objects] == [f"T{i}" for i in range(1, 11)]
    assert w.model_settings() == load_config_text(SERIAL).model_settings()  # defaults
    k = load_config(REPO / "configs" / "smoke.yaml")
    t = k.families.serial
    assert (t.count, t.allocation, t.palm.discrete()) == (14, "equal", (pytest.approx(0.08),))
    assert [o.key for o in k.objects] == ["T1", "T3", "T9"]
    r = k.resolution
    assert (r.joint_samples, r.commands) == (6, 32) and r.pose_step == pytest.approx(0.02)
    assert r.angle_step == pytest.approx(math.pi / 6)


# --------------------------------------------------------------------------- object files
class _FakeShape:
    id = "blob"

    def to_dict(self):
        return {"type": "circle", "radius": 0.03}


@pytest.fixture
def fake_objects(monkeypatch):
    """Stand in for handopt.objects.load_object_file so these tests check config's side
    of the contract whatever state the objects module is in."""
    import handopt.objects as objects

    class ObjectFileError(ValueError):
        pass

    def load_object_file(path):
        if "bad" in os.path.basename(path):
            raise ObjectFileError(f"{path}:2: radius: expected a length, got 'x'")
        return _FakeShape()

    monkeypatch.setattr(objects, "load_object_file", load_object_file, raising=False)
    monkeypatch.setattr(objects, "ObjectFileError", ObjectFileError, raising=False)
    return types.SimpleNamespace(error=ObjectFileError)


def test_object_file_relative_to_config(tmp_path, fake_objects):
    (tmp_path / "shapes").mkdir()
    (tmp_path / "shapes" / "blob.yaml").write_text("type: circle\nradius: 30 mm\n")
    (tmp_path / "shapes" / "bad.yaml").write_text("type: circle\nradius: x\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("objects: [T1, {file: shapes/blob.yaml}]\n" + SERIAL)
    c = load_config(cfg)
    assert [o.key for o in c.objects] == ["T1", "blob"]
    assert c.objects[1].path == str(tmp_path / "shapes" / "blob.yaml")
    canon = c.canonical()["objects"][1]
    assert canon["content"]["shape"] == {"type": "circle", "radius": 0.03}
    assert len(canon["content"]["sha256"]) == 64 and "path" not in canon
    h = c.hash()
    (tmp_path / "shapes" / "blob.yaml").write_text("type: circle\nradius: 31 mm\n")
    assert load_config(cfg).hash() != h  # the file's bytes are in the hash
    cfg.write_text("objects:\n  - {file: shapes/bad.yaml}\n" + SERIAL)
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    msg = str(info.value)
    assert msg.startswith(f"{cfg}:2: objects[0].file: invalid object file:"), msg
    assert "bad.yaml:2: radius:" in msg and "\n" not in msg
    cfg.write_text("objects: [{file: shapes/blob.yaml}, {file: ./shapes/blob.yaml}]\n" + SERIAL)
    with pytest.raises(ConfigError, match="'blob' again"):
        load_config(cfg)


def test_real_object_file(tmp_path):
    pytest.importorskip("handopt.objects.io")
    (tmp_path / "pear.yaml").write_text(
        "id: pear\nshapes:\n  - {type: circle, radius: 20 mm}\n"
        "  - {type: circle, radius: 15 mm, center: [25 mm, 0]}\n")
    (tmp_path / "broken.yaml").write_text("type: circle\nradius: -3 mm\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("objects: [t1, {file: pear.yaml}]\n" + SERIAL)
    c = load_config(cfg)
    assert [o.key for o in c.objects] == ["T1", "pear"]
    assert c.objects[1].content["shape"]["id"] == "pear"
    json.dumps(c.canonical(), allow_nan=False)
    cfg.write_text("objects: [{file: broken.yaml}]\n" + SERIAL)
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    msg = str(info.value)
    assert msg.startswith(f"{cfg}:1: objects[0].file: invalid object file: "), msg
    assert "broken.yaml:2:" in msg and "\n" not in msg


def test_coarse_study_config_is_the_study_at_another_resolution():
    """configs/modelw-coarse.yaml screens the study: the README compares its ranking with
    configs/modelw.yaml's design by design, which needs the very same designs."""
    from handopt.sweep.sampling import sample_designs

    w = load_config(REPO / "configs" / "modelw.yaml")
    c = load_config(REPO / "configs" / "modelw-coarse.yaml")
    r = c.resolution
    assert (r.joint_samples, r.commands) == (6, 64) and r.angle_step == pytest.approx(math.radians(30))
    assert r.pose_step == pytest.approx(0.02)
    d = w.resolution
    assert (r.pose_box, r.test_box) == (d.pose_box, d.test_box)
    assert c.model_settings()["constants"] == w.model_settings()["constants"]
    # T6 is left out: at 30° its period holds two steps, and it would score 0 for every design
    assert c.seed == w.seed and [o.key for o in c.objects] == [o.key for o in w.objects if o.key != "T6"]
    assert len(w.objects) == 10
    dw, dc = sample_designs(w), sample_designs(c)
    assert len(dc) == 6250
    assert [(d.topology, d.params) for d in dc] == [(d.topology, d.params) for d in dw]
    assert {d.design_id for d in dc}.isdisjoint(d.design_id for d in dw)  # ids carry the resolution
