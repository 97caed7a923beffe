# optimize's recall check (benchmarks/optimize_recall.py): every topology on one object
# (the square), 150 Sobol geometries x 2 palms = 300 designs, default resolution.
name: opt-one-object
seed: 4
objects: [T3]
# the default resolution (12 joint samples, 10 mm, 15 deg, 256 commands)
families:
  serial:
    topologies: all
    sampler: sobol
    count: 150
    allocation: proportional
    palm: {values: [60 mm, 100 mm]}
    d: {range: [20 mm, 60 mm]}
    phi_1: {range: [-45 deg, 45 deg]}
    phi: {range: [-90 deg, 90 deg]}
