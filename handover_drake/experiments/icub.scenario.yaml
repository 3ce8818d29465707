# The iCub's error budget (issue 22): the realistic profile with the real robot's errors.
# Every figure's source and derivation: docs/references.md, "The icub noise profile";
# the measured budget: scripts/icub_error_budget.py (docs/results.md).
object: sugar_box
first_hand: left
grasp: lateral
noise:
  # Stereo depth: one pixel of disparity is about 8 mm of depth at 0.35 m, so dz = z^2 d / 15.3
  # (d in px); an assumed disparity error of 0.5 px per pixel gives 0.5 / 15.3 = 0.033 z^2
  # (4.0 mm at 0.35 m).
  depth_std_per_z2: 0.033
  # A smooth disparity error of another 0.5 px, correlated over 40 px (an eighth of the image).
  depth_warp_per_z2: 0.033
  depth_warp_length: 40.0
  # Holes: no depth within 2 px of a jump of more than 2 cm (block matching at depth edges).
  depth_hole_jump: 0.02
  depth_hole_radius: 2.0
  # Eye-to-arm calibration: centimetres and degrees (the original's corrections moved
  # workspace points by 33-66 mm).
  calibration_translation_std: 0.022
  calibration_rotation_std: 0.05
  # Torso and neck encoders as the realistic profile; each arm's seven joints off by a
  # fixed angle more, about 1 cm at the hand.
  encoder_std: 0.005
  arm_joint_offset_std: 0.02
  # Fingertip skin: twice the realistic profile's noise.
  tactile_std: 0.02
  friction_variation: 0.2
  mass_variation: 0.1
perception:
  cloud_filter:
    method: kinematic
  # The hand registration reaches the profile's calibration error at the hand (centimetres,
  # as the look at both hands' first fit) and fits its rotation too (docs/results.md,
  # "In-hand localization under the icub profile").
  registration:
    start_reach: 3
    max_shift: 0.08
    rotation: true
