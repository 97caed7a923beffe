# optimize's recall check (benchmarks/optimize_recall.py): two-joint fingers only,
# 100 Sobol geometries x 3 palms = 300 designs, at the default resolution; the
# exhaustive sweep it is compared with takes a few minutes with -j 2.
name: opt-two-joint
seed: 3
objects: [T1, T3, T9]
# the default resolution (12 joint samples, 10 mm, 15 deg, 256 commands)
families:
  serial:
    topologies: [RR, RP, PR, PP]
    sampler: sobol
    count: 100
    allocation: equal
    palm: {values: [60 mm, 80 mm, 100 mm]}
    d: {range: [20 mm, 60 mm]}
    phi_1: {range: [-45 deg, 45 deg]}
    phi: {range: [-90 deg, 90 deg]}
