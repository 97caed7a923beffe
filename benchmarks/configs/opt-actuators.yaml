# optimize's recall check (benchmarks/optimize_recall.py): other actuator constants (half
# the torque, twice the force, a 30 mm stroke), three-joint fingers, 80 Sobol geometries
# x 2 palms = 160 designs on two objects, default resolution.
name: opt-actuators
seed: 5
objects: [T3, T5]
# the default resolution (12 joint samples, 10 mm, 15 deg, 256 commands)
constants: {torque: 0.05, force: 4.0, stroke: 30 mm}
families:
  serial:
    topologies: [RRR, RRP, RPR, PRR]
    sampler: sobol
    count: 80
    allocation: equal
    palm: {values: [60 mm, 100 mm]}
    d: {range: [20 mm, 60 mm]}
    phi_1: {range: [-45 deg, 45 deg]}
    phi: {range: [-90 deg, 90 deg]}
