"""Object files: the examples in configs/objects load, formats and defaults, and bad files
fail with file, line, key and what was expected (docs/cli.md)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from handopt.objects import ObjectFileError, builtin, load_object_file

MM = 1e-3
CONFIGS = "configs/objects"


def test_example_files_load():
    pear = load_object_file(f"{CONFIGS}/pear.yaml")
    assert (pear.id, pear.name) == ("pear", "pear-2circ")
    R1, R2, d = 25 * MM, 16 * MM, 30 * MM

    def seg(r, h):
        return r * r * math.acos(h / r) - h * math.sqrt(r * r - h * h)

    x = (d * d + R1 * R1 - R2 * R2) / (2 * d)
    lens = seg(R1, x) + seg(R2, d - x)
    assert pear.area == pytest.approx(math.pi * (R1**2 + R2**2) - lens, rel=1e-6)
    wedge = load_object_file(f"{CONFIGS}/wedge.yaml")
    assert wedge.id == "wedge" and wedge.area == pytest.approx(900 * MM**2, rel=1e-12)
    bottle = load_object_file(f"{CONFIGS}/bottle.yaml")
    t = np.linspace(0, 2 * np.pi, 200000, endpoint=False)
    body = shapely.Polygon(np.stack([25 * MM * np.cos(t), 40 * MM * np.sin(t)], 1))
    neck = shapely.box(-8 * MM, 25 * MM, 8 * MM, 65 * MM)
    u = body.union(neck)
    assert bottle.area == pytest.approx(u.area, rel=1e-6)
    # the file was re-centred: the raw centroid moved to the origin
    np.testing.assert_allclose(bottle.ellipses[0, :2], [-u.centroid.x, -u.centroid.y], atol=1e-8)


def test_file_formats_and_defaults(tmp_path):
    f = tmp_path / "thing.yaml"
    f.write_text("type: regular_polygon\nsides: 6\ncircumradius: 25 mm\nangle: 0 deg\n")
    s = load_object_file(f)
    assert (s.id, s.name) == ("thing", "thing")
    np.testing.assert_allclose(s.poly_vertices, builtin("T6").poly_vertices, atol=1e-15)
    f.write_text("shapes:\n  - {type: stadium, length: 80 mm, width: 30 mm}\n"
                 "  - {type: rectangle, size: [1 cm, 1 cm], center: [200 mm, 0], angle: 45 deg}\n"
                 "  - {type: ellipse, axes: [70 mm, 40 mm], center: [0, 100 mm]}\n")
    s = load_object_file(f)
    assert s._exact  # pairwise disjoint: closed-form mass properties
    assert s.area == pytest.approx(builtin("T8").area + 1e-4 + builtin("T7").area, rel=1e-12)


BAD = [
    ("shapes:\n  - {type: circle, radius: 0 mm}\n", 2, "shapes[0].radius", "positive"),
    ("shapes:\n  - type: circle\n    radius: -3 mm\n", 3, "shapes[0].radius", "positive"),
    ("type: ellipse\naxes: [10 mm, 0]\n", 2, "axes[1]", "positive"),
    ("type: polygon\nvertices: [[0, 0], [1 mm, 0]]\n", 2, "vertices", "at least 3"),
    ("type: polygon\nvertices:\n  - [0, 0]\n  - [1 mm, 0]\n  - [1 mm, 1 mm]\n  - [1 mm, 0]\n",
     2, "vertices", "repeated"),
    ("id: bow\ntype: polygon\nvertices: [[0, 0], [10 mm, 10 mm], [10 mm, 0], [0, 10 mm]]\n",
     3, "vertices", "self-intersecting"),
    ("type: polygon\nvertices: [[0, 0], [0, 10 mm], [10 mm, 0]]\n", 2, "vertices",
     "vertices are clockwise; list them counter-clockwise"),
    ("type: circle\nradius: .nan\n", 2, "radius", "finite"),
    ("type: circle\nradius: 5 mm\ncenter: [.inf, 0]\n", 3, "center[0]", "finite"),
    ("type: circle\nradius: 20\n", 2, "radius", "at most 10 m"),
    ("shapes:\n  - {type: circle, radius: 2 mm}\n  - {type: circle, radius: 2 mm, colour: red}\n",
     3, "shapes[1].colour", "unknown key"),
    ("shapes:\n  - {type: circle, radius: 2 mm}\n\n  - {type: blob, radius: 2 mm}\n",
     4, "shapes[1].type", "blob"),
    ("id: x\nshapes: []\nextra: 1\n", 3, "extra", "unknown key"),
    ("id: x\nshapes: []\n", 2, "shapes", "non-empty"),
    ("type: circle\nradius: 5 furlongs\n", 2, "radius", "unknown length unit"),
    ("type: circle\ncenter: [0, 0]\n", 1, "(top level)", "needs 'radius'"),
    ("type: stadium\nlength: 10 mm\nwidth: 20 mm\n", 2, "length", "width"),
    ("type: regular_polygon\nsides: 2.5\ncircumradius: 1 mm\n", 2, "sides", "integer"),
    ("type: rectangle\nsize: [1 mm]\n", 2, "size", "two lengths"),
    ("shapes:\n  - {type: circle, radius: 2 mm\n", 3, "(file)", "malformed"),
    ("a: 1\na: 2\n", 2, "(file)", "duplicate"),
    ("- 1\n- 2\n", 1, "(top level)", "mapping"),
    ("id: [1]\ntype: circle\nradius: 1 mm\n", 1, "id", "string"),
]


@pytest.mark.parametrize("text,line,key,what", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_file_errors(tmp_path, text, line, key, what):
    f = tmp_path / "obj.yaml"
    f.write_text(text)
    with pytest.raises(ObjectFileError) as info:
        load_object_file(f)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{f}:{line}: {key}: "), msg
    assert what in msg, msg
    assert isinstance(info.value, ValueError)


def test_file_too_large_and_missing(tmp_path):
    f = tmp_path / "big.yaml"
    f.write_text("type: circle\nradius: 1 mm\n" + "#" * 70000 + "\n")
    with pytest.raises(ObjectFileError, match=r"big\.yaml:1: .*limit"):
        load_object_file(f)
    with pytest.raises(ObjectFileError, match=r"nope\.yaml:1: "):
        load_object_file(tmp_path / "nope.yaml")
