# Second-hand (left) pose candidates X_OH2 for chips_can: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: chips_can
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
  shift_O: [0.0, 0.0, 0.07]
  orientations: 1
  depth: 0.0
  wrist_turn: true
candidates:
- name: side+f/0
  base: 0
  symmetry: 0
  xyz: [0.014031453609949222, -0.06778914595709142, 0.07]
  rpy: [1.5707963267948966, -0.0, 0.34906585039886584]
  fingertip: false
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [0.046046168256778444, -0.05169139569468799, 0.07]
  rpy: [1.5707963267948966, -0.0, 0.8726646259972068]
  fingertip: false
- name: side+f/2
  base: 0
  symmetry: 2
  xyz: [0.06572284930463722, -0.02174297770031297, 0.07]
  rpy: [1.5707963267948966, -0.0, 1.3962634015949256]
  fingertip: false
- name: side+f/3
  base: 0
  symmetry: 3
  xyz: [0.06778914595709142, 0.014031453609949222, 0.07]
  rpy: [1.5707963267948966, -0.0, 1.9198621771937625]
  fingertip: false
- name: side+f/4
  base: 0
  symmetry: 4
  xyz: [0.05169139569468799, 0.046046168256778444, 0.07]
  rpy: [1.5707963267948966, -0.0, 2.443460952792419]
  fingertip: false
- name: side+f/5
  base: 0
  symmetry: 5
  xyz: [0.02174297770031297, 0.06572284930463722, 0.07]
  rpy: [1.5707963267948966, -0.0, 2.967059728390174]
  fingertip: false
- name: side+f/6
  base: 0
  symmetry: 6
  xyz: [-0.014031453609949222, 0.06778914595709142, 0.07]
  rpy: [1.5707963267948966, -0.0, -2.7925268031909276]
  fingertip: false
- name: side+f/7
  base: 0
  symmetry: 7
  xyz: [-0.046046168256778444, 0.05169139569468799, 0.07]
  rpy: [1.5707963267948966, -0.0, -2.2689280275925863]
  fingertip: false
- name: side+f/8
  base: 0
  symmetry: 8
  xyz: [-0.06572284930463722, 0.02174297770031297, 0.07]
  rpy: [1.5707963267948968, -0.0, -1.7453292519948678]
  fingertip: false
- name: side+f/9
  base: 0
  symmetry: 9
  xyz: [-0.06778914595709142, -0.014031453609949222, 0.07]
  rpy: [1.5707963267948966, -0.0, -1.2217304763960306]
  fingertip: false
- name: side+f/10
  base: 0
  symmetry: 10
  xyz: [-0.05169139569468799, -0.046046168256778444, 0.07]
  rpy: [1.5707963267948968, -0.0, -0.6981317007973742]
  fingertip: false
- name: side+f/11
  base: 0
  symmetry: 11
  xyz: [-0.02174297770031297, -0.06572284930463722, 0.07]
  rpy: [1.5707963267948966, -0.0, -0.17453292519961916]
  fingertip: false
- name: side+f/12
  base: 0
  symmetry: 12
  xyz: [0.014031453609949222, 0.06778914595709142, -0.07]
  rpy: [-1.5707963267948966, -0.0, -0.34906585039886584]
  fingertip: false
- name: side+f/13
  base: 0
  symmetry: 13
  xyz: [-0.02174297770031297, 0.06572284930463722, -0.07]
  rpy: [-1.5707963267948966, -0.0, 0.17453292519961916]
  fingertip: false
- name: side+f/14
  base: 0
  symmetry: 14
  xyz: [-0.05169139569468799, 0.046046168256778444, -0.07]
  rpy: [-1.5707963267948968, -0.0, 0.6981317007973742]
  fingertip: false
- name: side+f/15
  base: 0
  symmetry: 15
  xyz: [-0.06778914595709142, 0.014031453609949222, -0.07]
  rpy: [-1.5707963267948966, -0.0, 1.2217304763960306]
  fingertip: false
- name: side+f/16
  base: 0
  symmetry: 16
  xyz: [-0.06572284930463722, -0.02174297770031297, -0.07]
  rpy: [-1.5707963267948968, -0.0, 1.7453292519948678]
  fingertip: false
- name: side+f/17
  base: 0
  symmetry: 17
  xyz: [-0.046046168256778444, -0.05169139569468799, -0.07]
  rpy: [-1.5707963267948966, -0.0, 2.2689280275925863]
  fingertip: false
- name: side+f/18
  base: 0
  symmetry: 18
  xyz: [-0.014031453609949222, -0.06778914595709142, -0.07]
  rpy: [-1.5707963267948966, -0.0, 2.7925268031909276]
  fingertip: false
- name: side+f/19
  base: 0
  symmetry: 19
  xyz: [0.02174297770031297, -0.06572284930463722, -0.07]
  rpy: [-1.5707963267948966, -0.0, -2.967059728390174]
  fingertip: false
- name: side+f/20
  base: 0
  symmetry: 20
  xyz: [0.05169139569468799, -0.046046168256778444, -0.07]
  rpy: [-1.5707963267948966, -0.0, -2.443460952792419]
  fingertip: false
- name: side+f/21
  base: 0
  symmetry: 21
  xyz: [0.06778914595709142, -0.014031453609949222, -0.07]
  rpy: [-1.5707963267948966, -0.0, -1.9198621771937625]
  fingertip: false
- name: side+f/22
  base: 0
  symmetry: 22
  xyz: [0.06572284930463722, 0.02174297770031297, -0.07]
  rpy: [-1.5707963267948966, -0.0, -1.3962634015949256]
  fingertip: false
- name: side+f/23
  base: 0
  symmetry: 23
  xyz: [0.046046168256778444, 0.05169139569468799, -0.07]
  rpy: [-1.5707963267948966, -0.0, -0.8726646259972068]
  fingertip: false
