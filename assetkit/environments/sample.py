"""Per-frame environment draws from the catalog (no map is decoded).

``env_id``: with ``indoor_share`` unset every map is equally likely; with it set, a frame is lit
by an indoor map with that probability (when the library has both kinds; maps stating no
setting count as outdoor), uniformly within the kind. ``env_rotation_deg`` is uniform in the
configured range, degrees about +Y, applied on top of the map's ``rotation_offset_deg`` (a
renderer sets the DomeLight's ``rotateY`` to offset + rotation). ``env_exposure_ev`` is the
DomeLight's total ``inputs:exposure``: the map's calibrated ``exposure_ev`` plus a uniform draw
in ± ``exposure_jitter_ev``. ``ground_plane``: a shadow-catching ground plane, with
``ground_plane_prob``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..library import Library
from ..recipes.scene import EnvironmentConfig
from .catalog import read_catalog

N_UNIFORMS = 5  # kind, map, rotation, exposure, ground plane


@dataclass
class EnvSampler:
    ids: np.ndarray  # (M,) object: env ids, sorted
    indoor: np.ndarray  # (M,) bool
    exposure_ev: np.ndarray  # (M,) float64: each map's calibrated exposure
    rotation_offset_deg: np.ndarray  # (M,)
    prims: dict[str, str]
    config: EnvironmentConfig

    @classmethod
    def from_library(cls, library: Library, config: EnvironmentConfig) -> EnvSampler:
        entries = read_catalog(library).sorted_entries()
        return cls(
            ids=np.array([e.env_id for e in entries], dtype=object),
            indoor=np.array([e.setting == "indoor" for e in entries], dtype=bool),
            exposure_ev=np.array([e.sidecar.exposure_ev for e in entries], dtype=np.float64),
            rotation_offset_deg=np.array([e.sidecar.rotation_offset_deg for e in entries], dtype=np.float64),
            prims={e.env_id: e.prim_path for e in entries},
            config=config,
        )

    def draw(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """``u`` (n, :data:`N_UNIFORMS`) -> map index (-1: the library has no maps), rotation,
        exposure, ground plane."""
        c, m, n = self.config, len(self.ids), len(u)
        if m == 0:
            index = np.full(n, -1, dtype=np.int64)
        elif c.indoor_share is None or self.indoor.all() or not self.indoor.any():
            index = np.minimum((u[:, 1] * m).astype(np.int64), m - 1)
        else:
            groups = [np.flatnonzero(~self.indoor), np.flatnonzero(self.indoor)]
            pick_indoor = u[:, 0] < c.indoor_share
            index = np.empty(n, dtype=np.int64)
            for flag, g in zip((False, True), groups, strict=True):
                sel = pick_indoor == flag
                index[sel] = g[np.minimum((u[sel, 1] * len(g)).astype(np.int64), len(g) - 1)]
        lo, hi = c.rotation_deg
        rotation = lo + (hi - lo) * u[:, 2]
        base = self.exposure_ev[np.maximum(index, 0)] if m else np.zeros(n)
        exposure = base + c.exposure_jitter_ev * (2 * u[:, 3] - 1)
        return {"index": index, "rotation": rotation, "exposure": exposure, "ground": u[:, 4] < c.ground_plane_prob}
