"""In-hand localization (paper Sec. 3.3): the Memory Unscented Particle Filter.

`config` holds its knobs, `mupf` the numpy core, `model` the exact point-to-face distances
of Eqs. 6-7, `views` synthetic partial views and ADD-S for tests and the benchmark, `gate`
the likelihood gate on an estimate, `system` the Drake LeafSystem `InHandLocalizer`. Import
the submodules: this package imports nothing, so that loading the config does not load
Open3D.
"""
