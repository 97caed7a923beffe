# Like tiny.yaml, but one palm width: every sweep task is one design (robustness tests
# count part files and rows per part).
name: tiny
seed: 7
objects: [T1, T3]
resolution:
  joint_samples: 4
  pose_step: 20 mm
  angle_step: 30 deg
  commands: 12
  boundary_iterations: 16
families:
  serial:
    topologies: [R, RR, RRR]
    sampler: sobol
    count: 6
    allocation: equal
    palm: {values: [80 mm]}
    d: {range: [30 mm, 60 mm]}
    phi_1: {range: [-20 deg, 20 deg]}
    phi: {range: [-60 deg, 60 deg]}
