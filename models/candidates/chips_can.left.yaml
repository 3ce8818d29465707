# Second-hand (left) pose candidates X_OH2 for chips_can: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: chips_can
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
  shift_O: [0.0, 0.0, 0.07]
  orientations: 1
  depth: 0.0
  wrist_turn: true
candidates:
- name: side+f/0
  base: 0
  symmetry: 0
  xyz: [0.0, -0.0685, 0.07]
  rpy: [1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [0.03425, -0.059322740159204, 0.07]
  rpy: [1.5707963267948966, -0.0, 0.5235987755984164]
  fingertip: false
- name: side+f/2
  base: 0
  symmetry: 2
  xyz: [0.059322740159204, -0.03425, 0.07]
  rpy: [1.5707963267948966, -0.0, 1.047197551196159]
  fingertip: false
- name: side+f/3
  base: 0
  symmetry: 3
  xyz: [0.0685, 0.0, 0.07]
  rpy: [1.5707963267948966, -0.0, 1.5707963267948966]
  fingertip: false
- name: side+f/4
  base: 0
  symmetry: 4
  xyz: [0.059322740159204, 0.03425, 0.07]
  rpy: [1.5707963267948966, -0.0, 2.094395102393634]
  fingertip: false
- name: side+f/5
  base: 0
  symmetry: 5
  xyz: [0.03425, 0.059322740159204, 0.07]
  rpy: [1.5707963267948966, -0.0, 2.6179938779913767]
  fingertip: false
- name: side+f/6
  base: 0
  symmetry: 6
  xyz: [0.0, 0.0685, 0.07]
  rpy: [1.5707963267948966, -0.0, 3.141592653589793]
  fingertip: false
- name: side+f/7
  base: 0
  symmetry: 7
  xyz: [-0.03425, 0.059322740159204, 0.07]
  rpy: [1.5707963267948966, -0.0, -2.6179938779913767]
  fingertip: false
- name: side+f/8
  base: 0
  symmetry: 8
  xyz: [-0.059322740159204, 0.03425, 0.07]
  rpy: [1.5707963267948966, -0.0, -2.094395102393634]
  fingertip: false
- name: side+f/9
  base: 0
  symmetry: 9
  xyz: [-0.0685, 0.0, 0.07]
  rpy: [1.5707963267948966, -0.0, -1.5707963267948966]
  fingertip: false
- name: side+f/10
  base: 0
  symmetry: 10
  xyz: [-0.059322740159204, -0.03425, 0.07]
  rpy: [1.5707963267948966, -0.0, -1.047197551196159]
  fingertip: false
- name: side+f/11
  base: 0
  symmetry: 11
  xyz: [-0.03425, -0.059322740159204, 0.07]
  rpy: [1.5707963267948966, -0.0, -0.5235987755984164]
  fingertip: false
- name: side+f/12
  base: 0
  symmetry: 12
  xyz: [0.0, 0.0685, -0.07]
  rpy: [-1.5707963267948966, -0.0, 0.0]
  fingertip: false
- name: side+f/13
  base: 0
  symmetry: 13
  xyz: [-0.03425, 0.059322740159204, -0.07]
  rpy: [-1.5707963267948966, -0.0, 0.5235987755984164]
  fingertip: false
- name: side+f/14
  base: 0
  symmetry: 14
  xyz: [-0.059322740159204, 0.03425, -0.07]
  rpy: [-1.5707963267948966, -0.0, 1.047197551196159]
  fingertip: false
- name: side+f/15
  base: 0
  symmetry: 15
  xyz: [-0.0685, 0.0, -0.07]
  rpy: [-1.5707963267948966, -0.0, 1.5707963267948966]
  fingertip: false
- name: side+f/16
  base: 0
  symmetry: 16
  xyz: [-0.059322740159204, -0.03425, -0.07]
  rpy: [-1.5707963267948966, -0.0, 2.094395102393634]
  fingertip: false
- name: side+f/17
  base: 0
  symmetry: 17
  xyz: [-0.03425, -0.059322740159204, -0.07]
  rpy: [-1.5707963267948966, -0.0, 2.6179938779913767]
  fingertip: false
- name: side+f/18
  base: 0
  symmetry: 18
  xyz: [0.0, -0.0685, -0.07]
  rpy: [-1.5707963267948966, -0.0, -3.141592653589793]
  fingertip: false
- name: side+f/19
  base: 0
  symmetry: 19
  xyz: [0.03425, -0.059322740159204, -0.07]
  rpy: [-1.5707963267948966, -0.0, -2.6179938779913767]
  fingertip: false
- name: side+f/20
  base: 0
  symmetry: 20
  xyz: [0.059322740159204, -0.03425, -0.07]
  rpy: [-1.5707963267948966, -0.0, -2.094395102393634]
  fingertip: false
- name: side+f/21
  base: 0
  symmetry: 21
  xyz: [0.0685, 0.0, -0.07]
  rpy: [-1.5707963267948966, -0.0, -1.5707963267948966]
  fingertip: false
- name: side+f/22
  base: 0
  symmetry: 22
  xyz: [0.059322740159204, 0.03425, -0.07]
  rpy: [-1.5707963267948966, -0.0, -1.047197551196159]
  fingertip: false
- name: side+f/23
  base: 0
  symmetry: 23
  xyz: [0.03425, 0.059322740159204, -0.07]
  rpy: [-1.5707963267948966, -0.0, -0.5235987755984164]
  fingertip: false
