# Candidate grasp settings that hold the first hand's grasp still in scripts/bench_grasp.py
# but lose campaign trials under noise (docs/decisions.md, "The stiffer grasp settings lose
# campaign trials"): not the defaults. The default handover otherwise.
object: sugar_box
first_hand: left
grasp: lateral
plant:
  time_step: 0.002
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap
perception:
  cloud_filter:
    method: kinematic
grasp_controller:
  force:
    centring_stiffness: 10.0
  object_position:
    grip_strength: 0.0
    proportional_gain: 40.0
    integral_gain: 20.0
hand:
  joint_damping: 0.05
