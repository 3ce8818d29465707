"""Point cloud acquisition and filtering (paper Sec. 3.2).

Pure cores (numpy/scipy): :mod:`.blob` and :mod:`.acquisition` (nearest blob
in H1), :mod:`.filters` (coarse box, Eq. 2 saturation, kinematic), and
:mod:`.cloud_filter` chaining them; :mod:`.hand_shapes` describes the hand's
geometry; :mod:`.systems` wraps the cores as Drake LeafSystems.
"""
