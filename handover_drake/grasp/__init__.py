"""Stable grasp with tactile feedback (Vezzani et al. 2017, Sec. 3.1, Fig. 2-3).

config: the knobs; controllers: approach, force PI, alpha_o PID and the geometry of Fig. 3;
tactile: the fingertip sensor model; gmm: the stable-grasp model; stabilizer: the state
machine; systems: the LeafSystems around them; wiring: those systems on a built station.
"""
