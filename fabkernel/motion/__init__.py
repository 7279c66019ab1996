"""Layer 1: motion data. C3D -> Motion -> cleaned Motion -> trajectories.

>>> from fabkernel.motion import load, clean, trajectories
>>> m = load("85_02.c3d")
>>> cleaned = clean(m)
>>> paths = trajectories(cleaned.motion, ["LHEE", "RHEE"])
"""

from .clean import Cleaned, CleanParams, CleanReport, Trajectory, clean, thesis_points, trajectories
from .filtering import FilterReport, cutoff_for_tolerance, lowpass
from .gaps import Gap, fill_gaps, find_gaps
from .labels import normalise, strip_prefix
from .load import load, missing_mask
from .motion import Motion, Source
from .resample import arc_length, resample_arclength
from .stillness import Cluster, collapse, find_stillness
from .vocabulary import DESIGN_MARKERS, DESIGN_PAIRS, vocabulary

__all__ = [
    "Cleaned", "CleanParams", "CleanReport", "Cluster", "DESIGN_MARKERS", "DESIGN_PAIRS",
    "FilterReport", "Gap", "Motion", "Source", "Trajectory", "arc_length", "clean", "collapse",
    "cutoff_for_tolerance", "fill_gaps", "find_gaps", "find_stillness", "load", "lowpass",
    "missing_mask", "normalise", "resample_arclength", "strip_prefix", "thesis_points", "trajectories", "vocabulary",
]
