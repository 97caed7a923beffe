# The Model W study's designs and objects at a coarse resolution, for screening: the same
# 6250 designs as configs/modelw.yaml (same seed and sample space), on its objects but
# the hexagon T6 (see objects below), about 15-20x faster (4.5-6 min with -j 2 on 2
# cores). Scores are not comparable with the default resolution's, rankings are close
# (docs/performance.md, "How long a study takes": Spearman 0.962 on the whole study, the default's top
# 10 within this one's top 75, its top 100 within the top 509). The first stage of a
# two-stage study (8 min 20 s in all, measured with serial model revision 1):
#   handopt sweep configs/modelw-coarse.yaml -j 2 -o coarse.parquet
#   handopt rank coarse.parquet --top 80 --format csv > shortlist.csv
#   handopt sweep configs/modelw.yaml -j 2 --designs shortlist.csv -o modelw.parquet
name: modelw-coarse
# The seed fixes the scrambled Sobol sequences (finger geometries and commands), so a
# re-run reproduces the same designs and scores bit for bit.
seed: 1

# The study's test objects but T6. The hexagon's symmetry period (60 deg) holds only two
# 30 deg steps, where serial revision 1's central difference in theta vanished and every
# design scored 0 on it. Revision 2's exact wrenches score it; it is still left out, so the
# screen is the one measured (docs/performance.md).
objects: [T1, T2, T3, T4, T5, T7, T8, T9, T10]

# Discretisation of the model (docs/model.md §4-§5): 6 samples per joint instead of 12, a
# 20 mm pose step instead of 10 mm, 30 deg orientation steps instead of 15, 64 sampled
# commands instead of 256; the pose box and test box are the default ones. (With a 20 mm
# step the 60 and 100 mm palms cannot share finger tables with the others.)
resolution: {joint_samples: 6, pose_step: 20 mm, angle_step: 30 deg, commands: 64}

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
