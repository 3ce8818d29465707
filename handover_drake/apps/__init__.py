"""Applications that build a whole station and run it: a stage or two on the station.

`hold` is `handover hold` (the grasp stage on the station), `cloud` is `handover cloud` and
the perception benches (acquisition, registration and filtering on the station). They sit
above the stages, so that no stage builds a station; the full pipeline is
:mod:`handover_drake.handover.pipeline`.
"""
