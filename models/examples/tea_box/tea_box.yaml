# A user's object, given only by its mesh and this file: a 42 x 75 x 150 mm tea box.
# `handover run --object models/examples/tea_box/tea_box.yaml` derives its grasp
# candidates and its localizer model from the mesh (cached on first use).
name: tea_box
mesh: tea_box.stl
mass: 0.15
rgba: [0.1, 0.6, 0.2, 1.0]
symmetry: {axis: z, order: 2, flip: true}
