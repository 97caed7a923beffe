# A pear: a union of two overlapping discs (non-convex waist, no rotational symmetry).
id: pear
name: pear-2circ
shapes:
  - {type: circle, radius: 25 mm, center: [0 mm, 0 mm]}
  - {type: circle, radius: 16 mm, center: [0 mm, 30 mm]}
