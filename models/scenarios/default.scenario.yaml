# The default handover: the sugar box in the left hand, passed to the right.
# Every field of handover_drake.scenario.Scenario may be set here; omitted
# fields keep their defaults.
object: sugar_box
first_hand: left
grasp: lateral
time_step: 0.002
contact_model: hydroelastic_with_fallback
discrete_contact_approximation: sap
seed: 0
