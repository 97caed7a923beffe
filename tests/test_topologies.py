"""Every topology against every built-in object at a coarse resolution (issue acceptance)."""
import math

import numpy as np
import pytest

from handopt.config import Constants, Resolution
from handopt.families.serial.design import SERIAL_TOPOLOGIES, SerialDesign
from handopt.families.serial.evaluate import evaluate_serial
from handopt.families.serial.metrics import METRICS
from handopt.objects import BUILTIN_IDS, builtin

C = Constants()
COARSE = Resolution(joint_samples=5, pose_step=0.02, angle_step=math.radians(30), commands=24)


def design_for(topology: str) -> SerialDesign:
    """A fixed, sensible design of each topology (links 40 mm, small offsets)."""
    k = len(topology)
    return SerialDesign(topology, 0.08, (0.045, 0.04, 0.035)[:k], (0.0, -0.3, -0.3)[:k])


@pytest.fixture(scope="module")
def scores():
    out = {}
    for topo in SERIAL_TOPOLOGIES:
        for obj in BUILTIN_IDS:
            out[topo, obj] = evaluate_serial(design_for(topo), builtin(obj), COARSE, C, seed=1, design_id=topo)
    return out


def test_all_topologies_all_objects_finite_nonnegative(scores):
    assert len(scores) == 14 * 10
    for key, s in scores.items():
        assert s["valid"], key
        for m in METRICS:
            assert np.isfinite(s[m]) and s[m] >= 0.0, (key, m, s[m])
        assert 0.0 <= s["cageable_fraction"] <= 1.0 and 0.0 < s["feasible_fraction"] <= 1.0


def H(scores, topo):
    return float(np.mean([scores[topo, o]["manipulability"] for o in BUILTIN_IDS]))


def test_single_joint_hands_score_zero(scores):
    # one joint per finger: each finger gives one wrench direction or none — a flat set
    for topo in ("R", "P"):
        assert H(scores, topo) == 0.0
        assert all(scores[topo, o]["manipulability_free"] == 0.0 for o in BUILTIN_IDS)


def test_a_three_joint_topology_beats_every_single_joint_one(scores):
    best3 = max(H(scores, t) for t in SERIAL_TOPOLOGIES if len(t) == 3)
    best1 = max(H(scores, t) for t in ("R", "P"))
    assert best3 > best1
    assert best3 > 0.005  # newtons: a real, not a rounding-level, difference
