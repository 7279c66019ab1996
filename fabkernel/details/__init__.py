"""Layer 4: fabrication details between parts.

``saddle`` (a straight bar saddle-cut onto the tubes it is welded to, with its cut length) and
``holes`` (through-holes drilled in grid bars for the rope rings). Importing this package is
cheap; build123d / OCC load with the modules.
"""

from __future__ import annotations

_LAZY = {"bar_between": "saddle", "drill": "holes", "drill_part": "holes"}


def __getattr__(name):  # PEP 562: lazy re-exports
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"{__name__}.{mod}"), name)
