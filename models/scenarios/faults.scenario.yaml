# The default handover with injected faults (issue 23): `handover run --scenario` this file.
# Each entry is a handover_drake.station.config.FaultConfig: a kind (FAULT_KINDS), a start
# time and a duration on simulated time (s), and a size for the kinds that have one
# (encoder_glitch rad, push N, localization_offset m). Omitted fields keep their defaults.
object: sugar_box
first_hand: left
grasp: lateral
perception:
  cloud_filter:
    method: kinematic
faults:
  # The camera's frames black around the first perception (about 2.2 s): retried.
  - kind: camera_black
    time: 1.5
    duration: 1.0
  # The second hand's index sensor frozen about 1 s into its grasp: the release waits for it.
  - kind: tactile_freeze
    time: 7.5
    duration: 1.0
    hand: second
    finger: 1
  # A 5 N sideways push on the object (world y) while the first hand carries it.
  - kind: push
    time: 4.0
    duration: 0.1
    size: 5.0
    direction: [0.0, 1.0, 0.0]
