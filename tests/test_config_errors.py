"""Broken configs are refused with one line naming the file, line and key: wrong keys,
types, units and values, impossible sample spaces, hostile YAML, and a fuzz test over
random YAML (every document loads or gives such a ConfigError)."""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import pytest
from config_cases import SERIAL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handopt.config import Config, ConfigError, load_config, load_config_text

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
    fractal = ("families:\n  fractal:\n    d_w: {linspace: [10 mm, 50 mm, 10000]}\n"
               "    r: {linspace: [5 mm, 20 mm, 1001]}\n")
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
