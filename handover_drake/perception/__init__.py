"""Point cloud acquisition and filtering (paper Sec. 3.2).

Pure cores (numpy/scipy): :mod:`.blob` and :mod:`.acquisition` (nearest blob
in the first hand's frame H1), :mod:`.filters` (coarse box, Eq. 2 saturation from
:mod:`.color`, kinematic), :mod:`.cloud_filter` chaining them. :mod:`.plant_shapes`
reads the hand's geometry (:mod:`handover_drake.station.hand_shapes`) from a MultibodyPlant
and :mod:`.synthetic` makes test scenes with known answers; :mod:`.systems` wraps the cores
as Drake LeafSystems. :mod:`.scores` rates a filtered cloud with the simulator's label image
and :mod:`.station_cloud` wires the systems to the station (run by
:mod:`handover_drake.apps.cloud`).
"""
