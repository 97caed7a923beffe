# A bottle: an ellipse body with a rectangular neck (overlapping union of two types).
id: bottle
shapes:
  - {type: ellipse, axes: [50 mm, 80 mm], center: [0, 0], angle: 0 deg}
  - {type: rectangle, size: [16 mm, 40 mm], center: [0 mm, 45 mm]}
