# Second-hand (right) pose candidates X_OH2 for mustard_bottle: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: mustard_bottle
second_hand: right
config:
  wrist_turn: 0.0
  offset_x: 0.0
  offset_z: 0.0
  approach_x: 0.0
  approach_z: 0.08
  max_pinch: 0.08
positions:
- name: side
  n_O: [0.0, 1.0, 0.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.05]
  orientations: 2
  depth: 0.0
  wrist_turn: true
- name: near
  n_O: [0.0, 1.0, 0.0]
  f_O: [1.0, 0.0, 0.0]
  shift_O: [0.0, 0.0, 0.02]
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
  xyz: [0.0, -0.0635, 0.05]
  rpy: [-1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [0.0, 0.0635, 0.05]
  rpy: [-1.5707963267948966, -0.0, -3.141592653589793]
  fingertip: false
- name: side-f/0
  base: 2
  symmetry: 0
  xyz: [0.0, -0.0635, 0.05]
  rpy: [1.5707963267948966, -0.0, 3.141592653589793]
  fingertip: false
- name: side-f/1
  base: 2
  symmetry: 1
  xyz: [0.0, 0.0635, 0.05]
  rpy: [1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: near+f/0
  base: 4
  symmetry: 0
  xyz: [0.0, -0.0635, 0.02]
  rpy: [-1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: near+f/1
  base: 4
  symmetry: 1
  xyz: [0.0, 0.0635, 0.02]
  rpy: [-1.5707963267948966, -0.0, -3.141592653589793]
  fingertip: false
- name: near-f/0
  base: 6
  symmetry: 0
  xyz: [0.0, -0.0635, 0.02]
  rpy: [1.5707963267948966, -0.0, 3.141592653589793]
  fingertip: false
- name: near-f/1
  base: 6
  symmetry: 1
  xyz: [0.0, 0.0635, 0.02]
  rpy: [1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: bottom+f/0
  base: 8
  symmetry: 0
  xyz: [0.0, 0.0, -0.111]
  rpy: [0.0, -0.0, 0.0]
  fingertip: false
- name: bottom+f/1
  base: 8
  symmetry: 1
  xyz: [0.0, 0.0, -0.111]
  rpy: [0.0, -0.0, 3.141592653589793]
  fingertip: false
