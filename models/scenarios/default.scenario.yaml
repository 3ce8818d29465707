# The default handover: the sugar box in the left hand, passed to the right.
# Every field of handover_drake.scenario.Scenario may be set here; omitted
# fields keep their defaults.
object: sugar_box
first_hand: left
grasp: lateral
# Drake's MultibodyPlantConfig; fields not named keep Scenario's defaults.
plant:
  time_step: 0.002
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap
seed: 0
# Hand removal by the hand's geometry (Sec. 5's future work) on the cloud the hand
# registration has aligned with it; "color" is the paper's Eq. 2.
perception:
  cloud_filter:
    method: kinematic
