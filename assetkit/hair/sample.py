"""Per-identity hair draws from the catalog.

Every identity gets eyebrows and eyelashes (when the library holds them), a scalp hair unless
``scalp_none`` says otherwise, and a beard with the gender's ``beard_*`` probability. Assets are
drawn uniformly among those whose ``gender_fit`` suits the identity: male and female identities
take their own fit or ``unisex``; neutral identities take ``unisex`` (any asset if there is
none). Colour: one per identity — the scalp asset's authored melanin/redness (a suitable scalp
asset's when the identity has none) plus a normal draw of ``colour_sd`` — shared by all parts;
each part (scalp, eyebrows, eyelashes, beard) deviates from it by ``part_jitter`` (normal). All
values are clipped to [0, 1] (a principled hair shader's melanin and melanin-redness).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..library import Library
from ..recipes.scene import HairConfig
from .catalog import read_catalog
from .paths import KINDS

N_UNIFORMS = 16  # scalp presence, 4 choices, beard presence, 2 colour normals, 8 part-jitter normals
GENDER_NAMES = ("male", "female", "neutral")


@dataclass
class HairSampler:
    ids: dict[str, np.ndarray]  # kind -> (A,) object asset ids, sorted
    fits: dict[str, np.ndarray]  # kind -> (A,) gender_fit strings
    colour: dict[str, np.ndarray]  # kind -> (A, 2) authored melanin, redness
    prims: dict[str, str]
    config: HairConfig

    @classmethod
    def from_library(cls, library: Library, config: HairConfig) -> HairSampler:
        cat = read_catalog(library)
        ids, fits, colour = {}, {}, {}
        for kind in KINDS:
            entries = cat.sorted_entries(kind)
            ids[kind] = np.array([e.asset_id for e in entries], dtype=object)
            fits[kind] = np.array([e.sidecar.gender_fit for e in entries], dtype=object)
            colour[kind] = np.array(
                [(e.sidecar.melanin, e.sidecar.redness) for e in entries], dtype=np.float64
            ).reshape(-1, 2)
        return cls(ids, fits, colour, {e.asset_id: e.prim_path for e in cat.entries.values()}, config)

    def _suitable(self, kind: str, gender: str) -> np.ndarray:
        fits = self.fits[kind]
        if gender == "neutral":
            own = np.flatnonzero(fits == "unisex")
            return own if own.size else np.arange(fits.size)
        return np.flatnonzero((fits == gender) | (fits == "unisex"))

    def _choose(self, kind: str, genders: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.full(len(u), -1, dtype=np.int64)
        for g in GENDER_NAMES:
            sel = genders == g
            pool = self._suitable(kind, g)
            if sel.any() and pool.size:
                out[sel] = pool[np.minimum((u[sel] * pool.size).astype(np.int64), pool.size - 1)]
        return out

    def draw(self, genders: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        """``genders`` (m,) names, ``u`` (m, :data:`N_UNIFORMS`) -> per kind an asset index (-1:
        none), ``melanin``/``redness`` (m,) identity colour (NaN without any hair asset) and
        ``part_melanin``/``part_redness`` (m, 4) per part in :data:`KINDS` order."""
        from scipy.special import ndtri

        c = self.config
        z = ndtri(np.clip(u[:, 6:16], 2.0**-60, 1.0 - 2.0**-53))
        chosen = {kind: self._choose(kind, genders, u[:, 1 + k]) for k, kind in enumerate(KINDS)}
        any_scalp = chosen["scalp"].copy()
        chosen["scalp"] = np.where(u[:, 0] < c.scalp_none, -1, chosen["scalp"])
        beard_p = np.select([genders == "male", genders == "female"], [c.beard_male, c.beard_female], c.beard_neutral)
        chosen["beard"] = np.where(u[:, 5] < beard_p, chosen["beard"], -1)
        base = np.full((len(u), 2), np.nan)
        for kind, idx in (("eyebrows", chosen["eyebrows"]), ("scalp", any_scalp)):  # scalp colour wins
            ok = idx >= 0
            base[ok] = self.colour[kind][idx[ok]]
        ident = np.clip(base + c.colour_sd * z[:, 0:2], 0.0, 1.0)
        parts = np.clip(ident[:, None, :] + c.part_jitter * z[:, 2:10].reshape(-1, 4, 2), 0.0, 1.0)
        return {
            **chosen,
            "melanin": ident[:, 0],
            "redness": ident[:, 1],
            "part_melanin": parts[..., 0],
            "part_redness": parts[..., 1],
        }
