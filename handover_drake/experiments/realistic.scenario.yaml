# The experiments' default scenario: the default handover under realistic noise.
# Every NoiseConfig field (handover_drake/station/config.py) with the value used here and why;
# campaigns pass --scenario models/scenarios/default.scenario.yaml for a noise-free run.
object: sugar_box
first_hand: left
grasp: lateral
noise:
  # Stereo depth at about 0.4 m from the iCub's eyes: a few mm per pixel.
  depth_std: 0.002
  # Camera-to-arm calibration (eye-hand) of the iCub: about 5 mm and 0.5 degree per axis.
  calibration_translation_std: 0.005
  calibration_rotation_std: 0.0087
  # Absolute encoders of the iCub joints: about 0.3 degree offset per joint.
  encoder_std: 0.005
  # Fingertip skin: about a fifth of the 0.05 N contact threshold.
  tactile_std: 0.01
  # Surface friction of the YCB objects and the fingertip silicone: +-20 %.
  friction_variation: 0.2
  # Contents of the boxes and bottle: +-10 % of the YCB mass.
  mass_variation: 0.1
# As the default scenario: the kinematic hand filter on the registered cloud.
perception:
  cloud_filter:
    method: kinematic
