"""Hair library: strand assets (USD BasisCurves) per kind — scalp, eyebrows, eyelashes, beard —
parented to the head joint, with per-identity sampling (see :mod:`.curves`, :mod:`.catalog`,
:mod:`.sample`)."""
