"""Tests for handopt.config: broken configs name file, line and key; defaults and units;
ParamSpec forms; hashing; the shipped configs; a fuzz test over random YAML."""
from __future__ import annotations

import json
import math
import os
import re
import types
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handopt.config import SERIAL_TOPOLOGIES, Config, ConfigError, ParamSpec, load_config, load_config_text

REPO = Path(__file__).resolve().parents[1]
DEG = math.pi / 180


def error_of(text: str, path: str = "<string>") -> str:
    with pytest.raises(ConfigError) as info:
        load_config_text(text, path=path)
    msg = str(info.value)
    assert "\n" not in msg and "Traceback" not in msg
    return msg


def assert_error(text: str, line: int, key: str, *fragments: str) -> str:
    msg = error_of(text)
    assert msg.startswith(f"<string>:{line}: {key}:"), msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


SERIAL = """\
families:
  serial:
    count: 100
"""


# --------------------------------------------------------------------------- broken
def test_unknown_key():
    text = "resolution:\n  jont_samples: 3\n" + SERIAL
    assert_error(text, 2, "resolution.jont_samples", "unknown key 'jont_samples'",
                 "expected one of:", "joint_samples")


def test_unknown_top_level_key():
    assert_error(SERIAL + "sede: 3\n", 4, "sede", "unknown key 'sede'", "seed")


def test_wrong_type():
    text = "resolution:\n  pose_step: 10 mm\n  joint_samples: ten\n" + SERIAL
    assert_error(text, 3, "resolution.joint_samples",
                 "expected an integer between 2 and 64, got 'ten'")


def test_bool_is_not_an_integer():
    assert_error("seed: true\n" + SERIAL, 1, "seed", "got True")


def test_negative_length():
    text = SERIAL + "    d: {range: [-20 mm, 60 mm]}\n"
    assert_error(text, 4, "families.serial.d.range[0]", "expected a length", "'-20 mm'")


def test_negative_constant_length():
    assert_error("constants:\n  r_link: -5 mm\n" + SERIAL, 2, "constants.r_link",
                 "expected a length in (0, 1] m")


def test_unknown_unit():
    assert_error("constants:\n  stroke: 40 mmm\n" + SERIAL, 2, "constants.stroke",
                 "unknown length unit 'mmm'")


def test_unknown_topology_letter():
    text = SERIAL + "    topologies:\n      - RR\n      - RX\n"
    assert_error(text, 6, "families.serial.topologies[1]", "R or P", "got 'RX'")


def test_topology_too_long_and_duplicate():
    assert_error(SERIAL + "    topologies: [RRRR]\n", 4, "families.serial.topologies[0]",
                 "'RRRR'")
    assert_error(SERIAL + "    topologies: [RR, RR]\n", 4, "families.serial.topologies[1]",
                 "each topology once")


def test_empty_object_list():
    assert_error("objects: []\n" + SERIAL, 1, "objects", "non-empty list", "an empty list")


def test_malformed_yaml():
    msg = error_of("name: x\nresolution:\n  joint_samples: [1, 2\n" + SERIAL)
    assert re.match(r"<string>:\d+: malformed YAML", msg), msg


def test_unknown_object_id():
    text = "objects:\n  - T1\n  - T11\n" + SERIAL
    assert_error(text, 3, "objects[1]", "T1, T2", "T10", "square-50", "got 'T11'")


def test_nonexistent_object_file(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("objects:\n  - T1\n  - {file: shapes/nope.yaml}\n" + SERIAL)
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    msg = str(info.value)
    assert msg.startswith(f"{cfg}:3: objects[1].file:"), msg
    assert "existing object file" in msg and str(tmp_path / "shapes" / "nope.yaml") in msg


def test_duplicate_key():
    text = "seed: 1\nname: a\nseed: 2\n" + SERIAL
    msg = error_of(text)
    assert msg.startswith("<string>:3: seed: duplicate key 'seed'"), msg
    nested = "resolution: {commands: 3, commands: 4}\nobjects: [T1, {file: a, file: b}]\n" + SERIAL
    assert error_of(nested).startswith("<string>:1: resolution.commands: duplicate key 'commands'")
    assert error_of(nested.replace("commands: 3, ", "")).startswith("<string>:2: objects[1].file: duplicate key")


def test_duplicate_object():
    assert_error("objects: [T3, square-50]\n" + SERIAL, 1, "objects[1]", "'T3' again")


def test_impossible_range():
    text = SERIAL + "    d:\n      range: [60 mm, 20 mm]\n"
    assert_error(text, 5, "families.serial.d.range", "lo < hi", "lo = 0.06", "hi = 0.02")


def test_impossible_linspace():
    assert_error(SERIAL + "    palm: {linspace: [0.1, 0.05, 3]}\n", 4,
                 "families.serial.palm.linspace", "lo <= hi")
    assert_error(SERIAL + "    palm: {linspace: [0.05, 0.1, 1]}\n", 4,
                 "families.serial.palm.linspace", "n = 1 exactly when lo == hi")


def test_range_with_grid_sampler():
    text = ("families:\n  serial:\n    sampler: grid\n    palm: 80 mm\n"
            "    d: {values: [20 mm]}\n    phi:\n      range: [-1, 1]\n")
    assert_error(text, 7, "families.serial.phi.range", "range needs sampler: sobol")


def test_default_range_with_grid_sampler():
    text = "families:\n  serial:\n    sampler: grid\n    d: {values: [0.03]}\n"
    assert_error(text, 2, "families.serial", "range needs sampler: sobol", "default of phi")


def test_nan():
    assert_error("constants:\n  torque: .nan\n" + SERIAL, 2, "constants.torque", "got nan")
    assert_error(SERIAL + "    palm: {values: [.inf]}\n", 4, "families.serial.palm.values[0]",
                 "got inf")


def test_python_object_tag():
    for tag in ("!!python/object:os.system {}", "!!python/object/apply:os.system [ls]",
                "!!python/name:os.system ''"):
        text = f"resolution: {tag}\n" + SERIAL
        msg = error_of(text)
        assert msg.startswith("<string>:1: resolution:") and "python/" in msg, msg


def test_test_box_outside_pose_box():
    text = "resolution:\n  test_box:\n    x: [-0.08, 0.08]\n    y: [0.0, 0.3]\n" + SERIAL
    assert_error(text, 4, "resolution.test_box.y", "inside pose_box y", "margin")
    # touching the pose box (no pose step of margin) is also refused
    text = "resolution:\n  test_box:\n    x: [-0.12, 0.0]\n" + SERIAL
    assert_error(text, 3, "resolution.test_box.x", "margin")


def test_count_missing_for_sobol():
    text = "families:\n  serial:\n    sampler: sobol\n"
    assert_error(text, 2, "families.serial.count", "required with sampler: sobol",
                 "got nothing")


def test_count_rules():
    assert_error("families:\n  serial:\n    count: 5\n", 3, "families.serial.count",
                 "between 14 and")
    text = ("families:\n  serial:\n    topologies: [RR]\n    sampler: grid\n    count: 3\n"
            "    d: 0.03\n    phi: 0\n")
    assert_error(text, 5, "families.serial.count", "no count with sampler: grid")
    assert_error("families:\n  fractal:\n    sampler: sobol\n", 2, "families.fractal.count",
                 "required")


def test_design_count_is_capped_before_sampling():
    """A grid is the product of its value counts; unchecked, 10**14 designs ran out of
    memory in itertools.product instead of failing at the family's line."""
    grid = ("families:\n  serial:\n    topologies: [RRR]\n    sampler: grid\n"
            "    palm: {linspace: [40 mm, 120 mm, 100]}\n    d: {linspace: [20 mm, 60 mm, 100]}\n"
            "    phi: {linspace: [-90 deg, 90 deg, 100]}\n")
    assert_error(grid, 2, "families.serial", "at most 10,000,000 designs", "got 100,000,000,000,000")
    sobol = "families:\n  serial:\n    count: 9000000\n    palm: {linspace: [40 mm, 120 mm, 100]}\n"
    assert_error(sobol, 2, "families.serial", "got 900,000,000 (count times the palm widths)")
    fractal = "families:\n  fractal:\n    d_w: {linspace: [10 mm, 50 mm, 10000]}\n    r: {linspace: [5 mm, 20 mm, 1001]}\n"
    assert_error(fractal, 2, "families.fractal", "got 40,040,000")


def test_design_count_counts_the_designs():
    from handopt.sweep.sampling import sample_designs

    text = ("families:\n  serial:\n    topologies: [R, RP]\n    sampler: grid\n"
            "    palm: {values: [40 mm, 80 mm]}\n    d: {values: [20 mm, 30 mm, 40 mm]}\n"
            "    phi_1: {values: [0, 10 deg]}\n    phi: 0\n  fractal:\n    n: {values: [1, 2]}\n"
            "    r: {values: [8 mm, 10 mm, 12 mm]}\n")
    cfg = load_config_text(text)
    fams = cfg.families
    assert fams.serial.design_count() == 2 * (3 * 2 + 3 * 2 * 3 * 1) == 48
    assert fams.fractal.design_count() == 6
    assert len(sample_designs(cfg)) == 48 + 6
    study = load_config(REPO / "configs" / "modelw.yaml").families.serial
    assert study.design_count() == 6250


def test_families_required_and_nonempty():
    assert_error("seed: 1\n", 1, "families", "families block")
    assert_error("families: {}\n", 1, "families", "at least one family")
    # a family with nothing under it is that family's defaults, as "resolution:" is
    assert_error("families: {serial: }\n", 1, "families.serial.count", "required with sampler: sobol")
    assert load_config_text("families:\n  fractal:\n").families.fractal.design_count() == 4


def test_top_level_must_be_mapping():
    assert_error("- a\n- b\n", 1, "(top level)", "mapping of config keys")
    assert_error("", 1, "(top level)", "empty document")


def test_paramspec_shape_errors():
    assert_error(SERIAL + "    palm: [0.08]\n", 4, "families.serial.palm", "{values: [...]}")
    assert_error(SERIAL + "    palm: {values: [0.08], range: [0.1, 0.2]}\n", 4,
                 "families.serial.palm", "exactly one of")
    assert_error(SERIAL + "    palm: {values: [0.08, 80 mm]}\n", 4,
                 "families.serial.palm.values[1]", "distinct")
    assert_error(SERIAL + "    phi: {values: [200 deg]}\n", 4, "families.serial.phi.values[0]",
                 "angle in [-180, 180] deg")
    assert_error("families:\n  fractal:\n    n: {values: [1, 7]}\n", 3,
                 "families.fractal.n.values[1]", "integer in [1, 6]")


def test_theta_limits_ordered():
    assert_error("constants:\n  theta_min: 10 deg\n  theta_max: -10 deg\n" + SERIAL, 3,
                 "constants.theta_max", "theta_min < theta_max")


def test_bad_date_scalar_and_bad_key():
    msg = error_of("seed: 2001-13-45\n" + SERIAL)
    assert msg.startswith("<string>:1:"), msg
    error_of("? !!set {a}\n: 1\n")  # an unhashable key must not escape as TypeError


def test_alias_bomb_refused():
    rows = ["a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for prev, cur in zip("abcdefg", "bcdefgh"):
        rows.append(f"{cur}: &{cur} [" + ", ".join([f"*{prev}"] * 10) + "]")
    assert "alias" in error_of("\n".join(rows) + "\n")


def test_file_too_large(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("name: x\n" + "# pad\n" * 200_000)
    with pytest.raises(ConfigError, match="limit"):
        load_config(big)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")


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


# --------------------------------------------------------------------------- fuzz
_KEYS = ["name", "seed", "objects", "resolution", "constants", "families", "serial",
         "fractal", "joint_samples", "pose_step", "angle_step", "pose_box", "test_box", "x",
         "y", "commands", "symmetric_fraction", "boundary_iterations", "fractal_offsets",
         "r_link", "stroke", "theta_min", "theta_max", "torque", "eps_cage", "topologies",
         "sampler", "count", "allocation", "palm", "d", "phi", "phi_1", "d_2", "n", "k_c",
         "theta_lim", "contact", "values", "linspace", "range", "file", "jont_samples"]
_TAGS = ["!!python/object:os.system", "!!python/name:os.system",
         "!!python/object/apply:os.system", "!!python/module:os", "!!set", "!!omap",
         "!!binary", "!!timestamp", "!!float", "!!int", "!!str", "!custom"]
_WORDS = ["all", "sobol", "grid", "equal", "proportional", "hertz", "T1", "T3", "T11",
          "square-50", "RR", "RX", "40 mm", "15 deg", "-20 mm", "1e6", ".nan", ".inf",
          "-.inf", "null", "~", "yes", "2001-13-45", "2001-12-14", "0x1F", "0o17", "1_000",
          "{", "]", "&a", "*a", "<<", ":", "'quoted'", '"dq\\x41"', "", "ten"]


def _scalar():
    return st.one_of(
        st.integers(-2**70, 2**70).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.sampled_from(_WORDS),
        st.text(max_size=8).map(json.dumps),
    )


def _tagged(inner):
    return st.tuples(st.sampled_from(_TAGS), inner).map(lambda t: f"{t[0]} {t[1]}")


_VALUE = st.recursive(
    st.one_of(_scalar(), _tagged(_scalar())),
    lambda kids: st.one_of(
        st.lists(kids, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.dictionaries(st.one_of(st.sampled_from(_KEYS), st.text(max_size=5).map(json.dumps)),
                        kids, max_size=5).map(
            lambda d: "{" + ", ".join(f"{k}: {v}" for k, v in d.items()) + "}"),
        _tagged(kids),
    ),
    max_leaves=20,
)
_DOC = st.one_of(
    st.dictionaries(st.sampled_from(_KEYS[:6] + ["bogus"]), _VALUE, max_size=6).map(
        lambda d: "".join(f"{k}: {v}\n" for k, v in d.items())),
    # a valid serial family as a base, so the deeper validation is reached too
    st.dictionaries(st.sampled_from(_KEYS[:5]), _VALUE, max_size=4).map(
        lambda d: SERIAL + "".join(f"{k}: {v}\n" for k, v in d.items())),
    _VALUE,
    st.text(max_size=40),
)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_DOC)
def test_fuzz_loads_or_config_error(text):
    calls = []
    saved = os.system, os.popen
    os.system = lambda *a, **k: calls.append(a) or 0
    os.popen = lambda *a, **k: calls.append(a)
    try:
        try:
            cfg = load_config_text(text)
        except ConfigError as exc:
            assert "\n" not in str(exc)
        else:
            assert isinstance(cfg, Config)
            json.dumps(cfg.canonical(), allow_nan=False)
    finally:
        os.system, os.popen = saved
    assert not calls, "YAML input ran a command"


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
