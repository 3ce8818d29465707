# Second-hand (right) pose candidates X_OH2 for little_cup: xyz (m), rpy (rad) of H2 in the object frame O.
# Written by scripts/generate_candidates.py; do not edit by hand.
object: little_cup
second_hand: right
config:
  wrist_turn: 0.0
  offset_x: 0.0
  offset_z: 0.015
  approach_x: 0.0
  approach_z: 0.08
  max_pinch: 0.08
  max_weight_moment: 0.27
positions:
- name: side
  n_O: [0.0, 0.998831395162741, 0.04833057042134162]
  f_O: [0.0, 0.0, 1.0]
  shift_O: [0.0, 0.0, 0.0]
  orientations: 2
  depth: 0.0115
  wrist_turn: false
candidates:
- name: side+f/0
  base: 0
  symmetry: 0
  xyz: [0.0, -0.0850689188198381, -0.004116239629231615]
  rpy: [0.0, -1.5224469211227476, -1.5707963267948966]
  fingertip: true
- name: side+f/1
  base: 0
  symmetry: 1
  xyz: [0.06015280936575392, -0.06015280936575392, -0.004116239629231615]
  rpy: [6.106226635438361e-16, -1.522446921122732, -0.7853981633977138]
  fingertip: true
- name: side+f/2
  base: 0
  symmetry: 2
  xyz: [0.0850689188198381, 0.0, -0.004116239629231615]
  rpy: [0.0, -1.5224469211227476, 0.0]
  fingertip: true
- name: side+f/3
  base: 0
  symmetry: 3
  xyz: [0.06015280936575392, 0.06015280936575392, -0.004116239629231615]
  rpy: [-6.106226635438361e-16, -1.522446921122732, 0.7853981633977138]
  fingertip: true
- name: side+f/4
  base: 0
  symmetry: 4
  xyz: [0.0, 0.0850689188198381, -0.004116239629231615]
  rpy: [0.0, -1.5224469211227476, 1.5707963267948966]
  fingertip: true
- name: side+f/5
  base: 0
  symmetry: 5
  xyz: [-0.06015280936575392, 0.06015280936575392, -0.004116239629231615]
  rpy: [6.661338147750939e-16, -1.522446921122732, 2.3561944901920793]
  fingertip: true
- name: side+f/6
  base: 0
  symmetry: 6
  xyz: [-0.0850689188198381, 0.0, -0.004116239629231615]
  rpy: [0.0, -1.5224469211227476, 3.141592653589793]
  fingertip: true
- name: side+f/7
  base: 0
  symmetry: 7
  xyz: [-0.06015280936575392, -0.06015280936575392, -0.004116239629231615]
  rpy: [-6.661338147750939e-16, -1.522446921122732, -2.3561944901920793]
  fingertip: true
- name: side-f/0
  base: 8
  symmetry: 0
  xyz: [0.0, -0.0850689188198381, -0.004116239629231615]
  rpy: [0.0, 1.5224469211227476, 1.5707963267948966]
  fingertip: true
- name: side-f/1
  base: 8
  symmetry: 1
  xyz: [0.06015280936575392, -0.06015280936575392, -0.004116239629231615]
  rpy: [-6.661338147750939e-16, 1.522446921122732, 2.3561944901920793]
  fingertip: true
- name: side-f/2
  base: 8
  symmetry: 2
  xyz: [0.0850689188198381, 0.0, -0.004116239629231615]
  rpy: [0.0, 1.5224469211227476, 3.141592653589793]
  fingertip: true
- name: side-f/3
  base: 8
  symmetry: 3
  xyz: [0.06015280936575392, 0.06015280936575392, -0.004116239629231615]
  rpy: [6.661338147750939e-16, 1.522446921122732, -2.3561944901920793]
  fingertip: true
- name: side-f/4
  base: 8
  symmetry: 4
  xyz: [0.0, 0.0850689188198381, -0.004116239629231615]
  rpy: [0.0, 1.5224469211227476, -1.5707963267948966]
  fingertip: true
- name: side-f/5
  base: 8
  symmetry: 5
  xyz: [-0.06015280936575392, 0.06015280936575392, -0.004116239629231615]
  rpy: [-6.106226635438361e-16, 1.522446921122732, -0.7853981633977138]
  fingertip: true
- name: side-f/6
  base: 8
  symmetry: 6
  xyz: [-0.0850689188198381, 0.0, -0.004116239629231615]
  rpy: [0.0, 1.5224469211227476, 0.0]
  fingertip: true
- name: side-f/7
  base: 8
  symmetry: 7
  xyz: [-0.06015280936575392, -0.06015280936575392, -0.004116239629231615]
  rpy: [6.106226635438361e-16, 1.522446921122732, 0.7853981633977138]
  fingertip: true
