# A user's object, given only by its mesh and this file: a 72 mm mug, 90 mm tall, with a
# handle. The mesh frame is as an exporter left it (turned and off the mug's centre); the
# grasps of both hands are synthesized from the mesh (--grasp auto, --candidates synth):
# `handover run --object models/examples/mug/mug.yaml`.
name: mug
mesh: mug.obj
mass: 0.118
rgba: [0.85, 0.85, 0.8, 1.0]
