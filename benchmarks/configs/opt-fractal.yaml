# optimize's recall check (benchmarks/optimize_recall.py) on the fractal family: 192 Sobol
# designs of depth 2-4 with joint springs and tip radii across their useful range, on the
# five non-circular objects whose stable_fraction varies most with them.
name: opt-fractal
seed: 5
objects: [T3, T4, T5, T9, T10]
families:
  fractal:
    sampler: sobol
    count: 192
    n: {values: [2, 3, 4]}
    k_s: {range: [1.0e-3, 1.0]}
    rho: {range: [10 mm, 40 mm]}
