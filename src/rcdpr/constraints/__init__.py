"""Step V (paper §3.5): the constraints evaluated at every (configuration, pose).

``statics`` (cable geometry, wrench matrix, eq. 3), ``wrench`` (capacity margin, tension
distribution, eqs. 5-6, 19-21), ``stiffness`` (elasto-static pose errors, eqs. 4, 8-9),
``collision`` (cable-cable and cable-environment interference, eq. 7) and ``evaluate`` (all of
them for a list of poses: the one source of truth per pose). Each compiled kernel
(``_*_kernels``, numba) sits beside the numpy reference it is tested against.
"""
