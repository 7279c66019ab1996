"""fabkernel: from motion-capture recordings of dance to fabrication data.

Layers (a lower layer never imports a higher one):
0 ``units``, ``tolerances``, ``errors`` -- 1 ``motion`` -- 2 ``curves``, ``choreography`` --
3 ``forms`` -- 4 ``parts``, ``details`` -- 5 ``designs``, ``checks`` --
6 ``drawings``, ``export`` -- 7 ``project``, ``cli``.
"""

__version__ = "0.1.0"
