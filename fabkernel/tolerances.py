"""Named tolerances, each with the reason for its value. Lengths in mm, times in s."""

from __future__ import annotations

#: Largest gap in a marker trajectory that cleaning fills by default. Half a second is about
#: the length of a step; beyond it the rigid-body relation between markers of one segment
#: drifts (skin and suit slide over the bone) and filling becomes guessing.
MAX_GAP_FILL_S = 0.5

#: Default low-pass cut-off of the zero-lag Butterworth filter. 6 Hz is the usual choice for
#: whole-body human motion: it keeps the gestures and removes the marker jitter.
FILTER_CUTOFF_HZ = 6.0

#: Order of the Butterworth filter, applied forwards and backwards (zero phase).
FILTER_ORDER = 4

#: Frame decimation the thesis applies to its 120 Hz recordings before modelling (3.1).
THESIS_DECIMATION = 4

#: A marker counts as still while it stays within this radius: about the size of the
#: marker ball plus the skin and floor wobble of a planted foot.
STILLNESS_RADIUS_MM = 25.0

#: ...for at least this long. A quarter second separates a planted foot or a held gesture
#: from the slow turn-around point of an ordinary swing.
STILLNESS_MIN_S = 0.25

#: Samples whose residual is negative, or whose coordinates are all within this distance of
#: the origin, are missing. Vicon writes exact zeros; exporters that round give tiny values.
MISSING_ORIGIN_MM = 1e-6
