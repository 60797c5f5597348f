"""avs: adaptive, uncalibrated visual servoing with affine image features.

After K. Hosoda, K. Ishida and M. Asada, "Utilizing Affine Description for Adaptive Visual
Servoing". Import graph: ``cli -> experiment -> {core, sim, logio}``; ``core`` is pure numerics,
``sim`` and ``logio`` never import each other, and nothing in ``core`` imports the simulation.
"""

__version__ = "0.1.0"
