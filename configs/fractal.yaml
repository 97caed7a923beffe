# The Fractal Hand family (Burdick & Tisdale, The Fractal Hand-I; docs/model.md §7): two
# planar fractal fingers of depth n facing each other on one prismatic closing actuator,
# scored by compliant grasp stability over test poses (centroid on the closing axis and
# 10 mm either side of it, every 15 deg of one symmetry period).
name: fractal
seed: 1
objects: [T1, T2, T3, T4, T5, T6, T7, T8, T9, T10]

resolution:
  fractal_angle_step: 15 deg
  fractal_offsets: [-10 mm, 0 mm, 10 mm]

families:
  fractal:
    sampler: grid
    n: {values: [1, 2, 3, 4]}        # tree depth: 2^n - 1 passive joints per finger
    d_w: {values: [40 mm]}           # level-1 triangle width (child joint spacing)
    d_p: {values: [20 mm]}           # level-1 triangle pitch (height)
    level_scale: {values: [0.5]}     # each level is half the size of its parent
    r: {values: [10 mm]}             # fingertip joint to tip surface point
    rho: {values: [20 mm]}           # fingertip radius (1 / curvature); rho >= r: flat tips rock stably
    k_s: {values: [1.0e-3]}          # joint springs, N m / rad
    k_c: {values: [1.0e6]}           # Hertz contact stiffness, N / m^1.5
    F_a: {values: [10.0]}            # actuator closing force, N
    theta_lim: {values: [60 deg]}    # passive joint limits
    opening_max: 300 mm
    contact: hertz
