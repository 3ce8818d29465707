# Second-hand (left) pose candidates X_OH2 for mustard_bottle: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: mustard_bottle
second_hand: left
config:
  wrist_turn: 0.3490658503988659
  offset_x: 0.01
  offset_z: 0.015
  approach_x: 0.0
  approach_z: 0.04
  max_pinch: 0.08
positions:
- name: side
  n_O: [0.0, 1.0, 0.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.05]
  orientations: 2
  depth: 0.0
  wrist_turn: true
- name: top
  n_O: [0.0, 0.0, -1.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.0]
  orientations: 2
  depth: 0.0
  wrist_turn: true
- name: bottom
  n_O: [0.0, 0.0, 1.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.0]
  orientations: 2
  depth: 0.0
  wrist_turn: true
candidates:
- name: side+f/0
  base: 0
  symmetry: 0
  xyz: [0.01745165504320591, -0.07718607216495049, 0.05]
  rpy: [1.5707963267948966, -0.0, 0.34906585039886584]
  fingertip: false
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [-0.01745165504320591, 0.07718607216495049, 0.05]
  rpy: [1.5707963267948966, -0.0, -2.7925268031909276]
  fingertip: false
- name: side-f/0
  base: 2
  symmetry: 0
  xyz: [-0.01745165504320591, -0.07718607216495049, 0.05]
  rpy: [-1.5707963267948966, -0.0, 2.7925268031909276]
  fingertip: false
- name: side-f/1
  base: 2
  symmetry: 1
  xyz: [0.01745165504320591, 0.07718607216495049, 0.05]
  rpy: [-1.5707963267948966, -0.0, -0.34906585039886584]
  fingertip: false
- name: top+f/0
  base: 4
  symmetry: 0
  xyz: [0.033697611851175174, 0.0, 0.12182147165228115]
  rpy: [0.0, 0.3490658503988659, 0.0]
  fingertip: false
- name: top+f/1
  base: 4
  symmetry: 1
  xyz: [-0.033697611851175174, 0.0, 0.12182147165228115]
  rpy: [0.0, 0.3490658503988659, 3.141592653589793]
  fingertip: false
- name: bottom+f/0
  base: 6
  symmetry: 0
  xyz: [0.033697611851175174, 0.0, -0.12182147165228115]
  rpy: [3.141592653589793, -0.3490658503988659, 0.0]
  fingertip: false
- name: bottom+f/1
  base: 6
  symmetry: 1
  xyz: [-0.033697611851175174, 0.0, -0.12182147165228115]
  rpy: [-3.141592653589793, -0.3490658503988659, 3.141592653589793]
  fingertip: false
