# The Model W whole-hand design study (docs/model.md §8; Bircher, Morgan & Dollar 2021).
# 14 serial topologies x 1250 Sobol finger geometries x 5 palm widths = 6250 designs,
# each scored on the ten built-in test objects. Run: handopt sweep configs/modelw.yaml
name: modelw
# The seed fixes the scrambled Sobol sequences (finger geometries and commands), so a
# re-run reproduces the same designs and scores bit for bit.
seed: 1

# The study's test objects: the ten built-ins T1-T10 (disks, polygons, an ellipse, a
# stadium and the two non-convex L and T shapes). This is also the default.
objects: [T1, T2, T3, T4, T5, T6, T7, T8, T9, T10]

# Discretisation of the model (docs/model.md §4-§5). Left at the defaults so that scores are
# comparable with every other default-resolution run: 12 samples per joint, a 10 mm /
# 15 deg pose grid over x in [-120, 120] mm, y in [-20, 220] mm, test poses in
# x in [-80, 80] mm, y in [0, 160] mm, 256 sampled commands (a quarter symmetric).
resolution: {}

# Actuator and geometry constants (docs/model.md §3), spelled out at their defaults because
# the scores depend on them: 5 mm link radius, 40 mm prismatic stroke, R joints over
# [-90, 90] deg, 0.1 N m torque and 2 N force sources, unit transmission, 1 mJ cage depth.
constants:
  r_link: 5 mm
  stroke: 40 mm
  theta_min: -90 deg
  theta_max: 90 deg
  torque: 0.1
  force: 2.0
  transmission: 1.0
  eps_cage: 1.0e-3

families:
  serial:
    # All 14 one- to three-joint R/P fingers: R P RR RP PR PP RRR RRP RPR RPP PRR PRP PPR PPP.
    topologies: all
    # 1250 finger geometries in total, drawn by scrambled Sobol per topology and split
    # across topologies in proportion to their parameter count (largest remainder).
    sampler: sobol
    count: 1250
    allocation: proportional
    # Every finger geometry is paired with each of the five palm widths.
    palm: {values: [40 mm, 60 mm, 80 mm, 100 mm, 120 mm]}
    # Link lengths of every joint.
    d: {range: [20 mm, 60 mm]}
    # Offset angles: the first joint's is narrower (it sets the finger's base direction),
    # later joints may bend either way by up to a right angle.
    phi_1: {range: [-45 deg, 45 deg]}
    phi: {range: [-90 deg, 90 deg]}
