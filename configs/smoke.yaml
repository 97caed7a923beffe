# CI smoke sweep: every code path of a serial sweep, in well under a minute.
# One finger geometry per topology on one palm width, three objects (a disk, a square and
# the non-convex L), and a coarse resolution. Its scores are NOT comparable with
# default-resolution runs; it checks that the pipeline works end to end.
name: smoke
seed: 1

# A circle (2-D wrench space), a polygon and a non-convex shape.
objects: [T1, T3, T9]

# Coarse grids: 6 samples per joint, a 20 mm / 30 deg pose grid, 32 commands (30 deg, not
# 45: the square needs at least three orientations per 90-degree period for a torque). The pose
# and test boxes stay at their defaults (both are multiples of 20 mm from the origin).
resolution:
  joint_samples: 6
  pose_step: 20 mm
  angle_step: 30 deg
  commands: 32

families:
  serial:
    # All 14 topologies, one Sobol finger geometry each (count 14, equal allocation).
    topologies: all
    sampler: sobol
    count: 14
    allocation: equal
    palm: {values: [80 mm]}
    d: {range: [20 mm, 60 mm]}
    phi_1: {range: [-45 deg, 45 deg]}
    phi: {range: [-90 deg, 90 deg]}
