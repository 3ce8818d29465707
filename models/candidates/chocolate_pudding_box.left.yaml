# Second-hand (left) pose candidates X_OH2 for chocolate_pudding_box: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: chocolate_pudding_box
second_hand: left
config:
  wrist_turn: 0.0
  offset_x: 0.0
  offset_z: 0.015
  approach_x: 0.0
  approach_z: 0.08
  max_pinch: 0.08
positions:
- name: side
  n_O: [0.0, 1.0, 0.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.02]
  orientations: 1
  depth: 0.01
  wrist_turn: false
- name: mid
  n_O: [0.0, 1.0, 0.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.0]
  orientations: 1
  depth: 0.01
  wrist_turn: false
candidates:
- name: side+f/0
  base: 0
  symmetry: 0
  xyz: [0.0, -0.11470000000000001, 0.02]
  rpy: [1.5707963267948966, -0.0, 0.0]
  fingertip: true
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [0.0, 0.11470000000000001, 0.02]
  rpy: [1.5707963267948966, -0.0, 3.141592653589793]
  fingertip: true
- name: side+f/2
  base: 0
  symmetry: 2
  xyz: [0.0, 0.11470000000000001, -0.02]
  rpy: [-1.5707963267948966, -0.0, 0.0]
  fingertip: true
- name: side+f/3
  base: 0
  symmetry: 3
  xyz: [0.0, -0.11470000000000001, -0.02]
  rpy: [-1.5707963267948966, -0.0, -3.141592653589793]
  fingertip: true
- name: mid+f/0
  base: 4
  symmetry: 0
  xyz: [0.0, -0.11470000000000001, 0.0]
  rpy: [1.5707963267948966, -0.0, 0.0]
  fingertip: true
- name: mid+f/1
  base: 4
  symmetry: 1
  xyz: [0.0, 0.11470000000000001, 0.0]
  rpy: [1.5707963267948966, -0.0, 3.141592653589793]
  fingertip: true
- name: mid+f/2
  base: 4
  symmetry: 2
  xyz: [0.0, 0.11470000000000001, 0.0]
  rpy: [-1.5707963267948966, -0.0, 0.0]
  fingertip: true
- name: mid+f/3
  base: 4
  symmetry: 3
  xyz: [0.0, -0.11470000000000001, 0.0]
  rpy: [-1.5707963267948966, -0.0, -3.141592653589793]
  fingertip: true
