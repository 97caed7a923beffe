"""rank's aggregates and Pareto front against their definitions (docs/model.md §8), on
hand-made results."""
import itertools

import numpy as np
import pandas as pd
import pytest

from handopt.families.serial.family import PARAM_COLUMNS as SERIAL_PARAM_COLUMNS
from handopt.families.serial.metrics import METRICS as SERIAL_METRICS
from handopt.rank import aggregate_designs, pareto_front, rank


def _results(m):
    """Serial results with manipulability ``m[design][object]`` (other metrics derived)."""
    rows = []
    for d, per_obj in enumerate(m):
        for o, v in enumerate(per_obj):
            row = {c: 0.01 * (d + 1) for c in SERIAL_PARAM_COLUMNS}
            row.update({k: v / (k_i + 2) for k_i, k in enumerate(SERIAL_METRICS)})
            row.update(manipulability=v, design_id=f"d{d}", family="serial", topology="RR" if d % 2 else "R",
                       object=f"T{o + 1}", valid=True, error="")
            rows.append(row)
    return pd.DataFrame(rows)


def test_H_and_H_norm_follow_their_definitions():
    m = np.array([[0.2, 0.0, 3.0],
                  [0.4, 0.0, 2.0],
                  [0.1, 0.0, 6.0],
                  [0.0, 0.0, 0.0]])
    agg = aggregate_designs(_results(m)).set_index("design_id")
    best = m.max(axis=0)
    for d in range(len(m)):
        assert agg.loc[f"d{d}", "H"] == pytest.approx(m[d].mean(), abs=1e-15)
        # each object's score over the best design's on it; an object nobody scores on counts 0
        norm = np.mean([m[d, o] / best[o] if best[o] > 0 else 0.0 for o in range(m.shape[1])])
        assert agg.loc[f"d{d}", "H_norm"] == pytest.approx(norm, abs=1e-15)
        assert agg.loc[f"d{d}", "cageable_fraction"] == pytest.approx((m[d] / 5).mean(), abs=1e-15)
    # the two orders differ here: d2 has the best H (6 on one object), d1 the best H_norm
    assert list(rank(agg.reset_index(), "H")["design_id"][:2]) == ["d2", "d0"]
    assert rank(agg.reset_index(), "H_norm")["design_id"].iloc[0] == "d1"


def _brute_front(X):
    front = []
    for i, a in enumerate(X):
        if np.isnan(a).any():
            front.append(False)
            continue
        dominated = any(not np.isnan(b).any() and all(b >= a) and any(b > a) for j, b in enumerate(X) if j != i)
        front.append(not dominated)
    return np.array(front)


@pytest.mark.parametrize("seed", range(5))
def test_pareto_front_is_the_non_dominated_set(seed):
    rng = np.random.default_rng(seed)
    # values on a coarse lattice, so that ties and duplicates occur; a few NaN rows
    X = rng.integers(0, 5, size=(40, 3)).astype(float)
    X[rng.choice(40, 3, replace=False), rng.integers(0, 3)] = np.nan
    df = pd.DataFrame(X, columns=["a", "b", "c"])
    for cols in itertools.chain(itertools.combinations("abc", 2), [tuple("abc")]):
        got = pareto_front(df, list(cols))
        want = _brute_front(df[list(cols)].to_numpy())
        assert np.array_equal(got, want), cols
    assert 0 < pareto_front(df, ["a", "b", "c"]).sum() < 40


def test_families_with_keeps_the_families_that_have_the_metrics():
    from handopt.rank import families_with

    designs = pd.DataFrame({"design_id": ["a", "b", "c"], "family": ["serial", "serial", "fractal"],
                            "topology": ["RR", "RP", "n2"], "H": [0.2, 0.1, np.nan],
                            "cageable_fraction": [0.5, 0.4, np.nan], "stable_fraction": [np.nan, np.nan, 0.7]})
    keep, out = families_with(designs)
    assert list(keep) == ["fractal", "serial"] and out == {}
    assert "H" not in keep["fractal"].columns and "stable_fraction" not in keep["serial"].columns
    keep, out = families_with(designs, "H", ["H", "cageable_fraction"])
    assert list(keep) == ["serial"] and out == {"fractal": ["H", "cageable_fraction"]}
    with pytest.raises(KeyError, match="metric 'nope' is not a fractal or serial metric"):
        families_with(designs, "nope")
    with pytest.raises(KeyError, match=r"--pareto: unknown metric\(s\) nope"):
        families_with(designs, None, ["H", "nope"])
    with pytest.raises(KeyError, match="no family has all of stable_fraction, H"):
        families_with(designs, "stable_fraction", ["H"])


def test_coverage_notes_count_short_failed_and_unrankable_designs():
    """A design whose evaluations all failed has no score (rank drops it); one with some
    failed is averaged over the rest. Both used to vanish or rank without a word."""
    from handopt.rank import coverage

    d = pd.DataFrame({"n_objects": [10, 10, 10, 6], "n_errors": [0, 2, 10, 0]})
    notes, short = coverage(d, "serial", expected=10)
    assert short.tolist() == [False, True, True, True]
    assert notes[0].startswith("3 of 4 serial designs have good results on fewer objects than 10")
    assert notes[1] == "2 serial designs had failed evaluations; 1 had no evaluation that succeeded, so no score and no rank"
    notes, short = coverage(d.iloc[:1], "serial")
    assert notes == [] and not short.any()
    notes, short = coverage(d.iloc[[0, 3]], "fractal")  # no manifest: against the best-covered design
    assert short.tolist() == [False, True] and notes == [
        "1 of 2 fractal designs has good results on fewer objects than 10 (a sweep not yet finished, or failed "
        "evaluations); their means are over the objects they have (columns n_objects, n_errors)"]
