# A user's object, given only by its mesh and this file: a 66 mm soup can, 101 mm tall,
# 349 g (the YCB tomato soup can's size and mass). Its mesh frame is turned and off the
# can's centre; no symmetry is declared, since none of its axes is along the can's.
# `handover run --object models/examples/soup_can/soup_can.yaml`.
name: soup_can
mesh: soup_can.ply
mass: 0.349
rgba: [0.75, 0.1, 0.1, 1.0]
