# A wedge: a single convex polygon (vertices counter-clockwise), given at top level.
id: wedge
name: wedge-60x30
type: polygon
vertices: [[0 mm, 0 mm], [60 mm, 0 mm], [60 mm, 30 mm]]
