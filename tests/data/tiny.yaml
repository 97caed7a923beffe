# A few seconds of sweep for the end-to-end tests (30 deg: three orientations of the
# square per period).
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
    count: 3
    allocation: equal
    palm: {values: [60 mm, 100 mm]}
    d: {range: [30 mm, 60 mm]}
    phi_1: {range: [-20 deg, 20 deg]}
    phi: {range: [-60 deg, 60 deg]}
