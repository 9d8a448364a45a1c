"""Outfit sampling: one outfit per row, as catalogued asset ids per slot.

Rules, applied to every row:

- exactly one ``top`` and one ``bottom``, or one one-piece (a top whose sidecar says
  ``one_piece``; its row has no top and no bottom) with probability ``one_piece``;
- then, each with its probability, at most one asset of each optional category: ``gloves``,
  ``watch``, ``bracelet``, ``ring``, ``headwear``, ``facewear``, ``glasses``. A sided asset
  fills the hand/wrist slots of its ``side`` (``both`` fills left and right), so no wrist
  carries two watches and no two facewear items are worn;
- no ring or bracelet on a gloved hand;
- no two garments in coverage conflict (overlapping UV coverage on the same ``layer``,
  see :mod:`.coverage`);
- when the identity's gender is given, only assets whose ``gender_fit`` suits it: male →
  male or unisex, female → female or unisex, neutral → unisex.

An optional slot whose draw says "worn" but where no asset is allowed stays empty, so the
realised rates can fall below the configured probabilities where rules bind.

Sampling is vectorised over rows: all uniforms are drawn up front as one (n, 17) array
(row i's draws do not depend on n, so a longer sample extends a shorter one), and each slot
is chosen for all rows at once from a rows x candidates "allowed" mask.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..budgets import MAX_JSON_BYTES
from ..errors import AssetkitError, BadArgument, EmptyLibrary, LibraryError, UnknownGender
from ..library import Library
from ..safe_io import read_regular_bytes
from .catalog import ClothingCatalog, read_catalog
from .categories import GARMENT
from .coverage import COVERAGE_SIZE, conflict_matrix

OPTIONAL = ("gloves", "watch", "bracelet", "ring", "headwear", "facewear", "glasses")
SIDED = ("gloves", "watch", "bracelet", "ring")
DEFAULT_PROBABILITIES = {
    "one_piece": 0.15,
    "gloves": 0.08,
    "watch": 0.35,
    "bracelet": 0.2,
    "ring": 0.25,
    "headwear": 0.3,
    "facewear": 0.06,
    "glasses": 0.25,
}
SLOTS = (
    "top",
    "bottom",
    "one_piece",
    *(f"{c}_{s}" for c in SIDED for s in ("left", "right")),
    "headwear",
    "facewear",
    "glasses",
)
GENDERS = ("male", "female", "neutral")


def slot_category(slot: str) -> str:
    """The category whose assets fill ``slot`` (``one_piece`` -> ``top``, ``ring_left`` -> ``ring``)."""
    if slot == "one_piece":
        return "top"
    base, _, side = slot.rpartition("_")
    return base if base in SIDED and side in ("left", "right") else slot


_UNKNOWN = 3  # gender code of a row whose identity's gender is not given
_FITS = {"male": ("male", "unisex"), "female": ("female", "unisex"), "neutral": ("unisex",)}
_SIDE_CODE = {"": 0, "left": 1, "right": 2, "both": 3}
_DRAWS = 17
N_UNIFORMS = _DRAWS  # uniforms one outfit consumes
CHUNK = 16384  # rows per chunk: bounds the rows x candidates masks


@dataclass(frozen=True)
class OutfitConfig:
    """Per-category probabilities (see :data:`DEFAULT_PROBABILITIES`), each in [0, 1]."""

    probabilities: dict = field(default_factory=lambda: dict(DEFAULT_PROBABILITIES))

    def __post_init__(self):
        validate_probabilities(self.probabilities)

    def with_overrides(self, overrides: dict[str, float]) -> OutfitConfig:
        return OutfitConfig({**self.probabilities, **validate_probabilities(overrides)})

    @classmethod
    def from_dict(cls, data: dict) -> OutfitConfig:
        """From ``{"probabilities": {name: p}}``; names not given keep their default."""
        if not isinstance(data, dict) or set(data) - {"probabilities"}:
            extra = sorted(set(data) - {"probabilities"}) if isinstance(data, dict) else [type(data).__name__]
            raise BadArgument(f"outfit config: unknown key(s) {extra}; the only key is 'probabilities'")
        probs = data.get("probabilities", {})
        if not isinstance(probs, dict):
            raise BadArgument("outfit config: 'probabilities' must be an object of name: probability")
        return cls().with_overrides(probs)

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> OutfitConfig:
        """Read a ``.json`` or ``.toml`` config file."""
        path = Path(path)
        try:
            raw = read_regular_bytes(path, MAX_JSON_BYTES, "outfit config", allow_empty=True)
        except AssetkitError as exc:
            raise BadArgument(f"outfit config cannot be read ({exc.message})", path=path) from None
        try:
            if path.suffix.lower() == ".toml":
                import tomllib

                data = tomllib.loads(raw.decode("utf-8"))
            else:
                data = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            raise BadArgument(f"outfit config does not parse ({exc})", path=path) from None
        try:
            return cls.from_dict(data)
        except BadArgument as exc:
            raise BadArgument(exc.message, path=path) from None


def validate_probabilities(probs: dict) -> dict[str, float]:
    """``probs`` with float values; :class:`BadArgument` for unknown names or values outside [0, 1]."""
    out = {}
    for k, v in probs.items():
        if k not in DEFAULT_PROBABILITIES:
            raise BadArgument(f"unknown outfit probability {k!r}; expected one of {', '.join(DEFAULT_PROBABILITIES)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 <= v <= 1:
            raise BadArgument(f"outfit probability {k!r} must be a number in [0, 1], got {v!r}")
        out[k] = float(v)
    return out


def gender_codes(genders, n: int) -> np.ndarray:
    """int8 (n,) codes 0 male, 1 female, 2 neutral, 3 not given, from None, a str, or an
    array-like of str/None of length n."""
    if genders is None:
        return np.full(n, _UNKNOWN, dtype=np.int8)
    if isinstance(genders, str):
        genders = [genders] * n
    arr = np.asarray(genders, dtype=object)
    if arr.shape != (n,):
        raise BadArgument(f"genders must have one entry per outfit ({n}), got shape {arr.shape}")
    codes = np.full(n, _UNKNOWN, dtype=np.int8)
    for code, g in enumerate(GENDERS):
        codes[arr == g] = code
    bad = ~np.isin(arr, np.array([*GENDERS, None, ""], dtype=object))
    if bad.any():
        raise UnknownGender(f"gender {arr[bad][0]!r} is not one of {', '.join(GENDERS)} (or empty)")
    return codes


class OutfitSampler:
    """Samples outfits from a catalog; build once, call :meth:`sample` per batch of identities."""

    def __init__(self, catalog: ClothingCatalog, coverages: dict[str, np.ndarray], config: OutfitConfig | None = None):
        self.config = config or OutfitConfig()
        entries = catalog.sorted_entries()
        self.entries = entries
        self.ids = np.array([e.asset_id for e in entries], dtype=object)  # (N,) asset ids, sorted
        n = len(entries)
        self.category = np.array([e.category for e in entries], dtype=object)
        self.side = np.array([_SIDE_CODE[e.sidecar.side] for e in entries], dtype=np.int8)
        self.one_piece = np.array([e.sidecar.one_piece for e in entries], dtype=bool)
        self.is_garment = np.array([e.kind == GARMENT for e in entries], dtype=bool)
        # ok[g, i]: asset i may be worn by gender code g (row 3: gender not given).
        self.ok = np.ones((4, n), dtype=bool)
        fits = np.array([e.sidecar.gender_fit for e in entries], dtype=object)
        for code, g in enumerate(GENDERS):
            self.ok[code] = np.isin(fits, _FITS[g])
        fractions = np.zeros((n, COVERAGE_SIZE, COVERAGE_SIZE), dtype=np.uint8)
        for i, e in enumerate(entries):
            if e.kind == GARMENT:
                fractions[i] = coverages[e.asset_id]
        layers = np.array([e.sidecar.layer if e.kind == GARMENT else 10_000 + i for i, e in enumerate(entries)])
        self.conflict = conflict_matrix(fractions, layers) if n else np.zeros((0, 0), dtype=bool)
        self.tops = np.flatnonzero((self.category == "top") & ~self.one_piece)
        self.one_pieces = np.flatnonzero((self.category == "top") & self.one_piece)
        self.bottoms = np.flatnonzero(self.category == "bottom")
        self.by_category = {c: np.flatnonzero(self.category == c) for c in OPTIONAL}
        # usable_top[g, k]: top k has at least one bottom gender g may wear without conflict.
        pair_ok = ~self.conflict[np.ix_(self.tops, self.bottoms)]
        self.usable_top = (
            np.stack(
                [self.ok[g][self.tops] & (pair_ok & self.ok[g][self.bottoms][None, :]).any(axis=1) for g in range(4)]
            )
            if len(self.tops)
            else np.zeros((4, 0), dtype=bool)
        )

    @classmethod
    def from_library(cls, library: Library, config: OutfitConfig | None = None) -> OutfitSampler:
        """Read the catalog and the stored coverage masks of ``library``."""
        catalog = read_catalog(library)
        coverages = {}
        for e in catalog.sorted_entries(GARMENT):
            path = library.root / e.coverage
            try:
                arr = np.load(path, allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise LibraryError(
                    f"coverage mask of {e.asset_id} cannot be read ({exc}); re-ingest it", path=path
                ) from None
            if arr.shape != (COVERAGE_SIZE, COVERAGE_SIZE) or arr.dtype != np.uint8:
                raise LibraryError(
                    f"coverage mask of {e.asset_id} has shape {arr.shape} {arr.dtype}; expected "
                    f"({COVERAGE_SIZE}, {COVERAGE_SIZE}) uint8",
                    path=path,
                )
            coverages[e.asset_id] = arr
        return cls(catalog, coverages, config)

    # --- sampling -------------------------------------------------------------------------
    def _check_base(self, codes: np.ndarray) -> None:
        for g in np.unique(codes):
            if not (self.usable_top[g].any() or self.ok[g][self.one_pieces].any()):
                who = "any identity" if g == _UNKNOWN else f"gender {GENDERS[g]!r}"
                raise EmptyLibrary(
                    f"no top + bottom pair (without a coverage conflict) or one-piece fits {who}; ingest more garments"
                )

    def sample_indices(
        self, n: int, rng: np.random.Generator | None, genders=None, uniforms: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Asset indices (into :attr:`ids`) per slot, int64 (n,), -1 where the slot is empty.

        ``uniforms`` (n, :data:`N_UNIFORMS`) in [0, 1) replaces the draws from ``rng`` (render
        recipes pass counter-based per-identity uniforms, so one row can be regenerated alone)."""
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            raise BadArgument(f"the number of outfits must be a non-negative integer, got {n!r}")
        codes = gender_codes(genders, int(n))
        if n and not len(self.ids):
            raise EmptyLibrary("the library holds no clothing; ingest a clothing root first")
        self._check_base(codes)
        if uniforms is None:
            if rng is None:
                raise BadArgument("sample_indices needs a numpy Generator or explicit uniforms")
            draws = rng.random((int(n), _DRAWS))
        else:
            draws = np.asarray(uniforms, dtype=np.float64)
            if draws.shape != (int(n), _DRAWS):
                raise BadArgument(f"outfit uniforms must have shape ({n}, {_DRAWS}), got {draws.shape}")
            if draws.size and not (np.isfinite(draws).all() and draws.min() >= 0.0 and draws.max() < 1.0):
                raise BadArgument("outfit uniforms must lie in [0, 1)")
        out = {s: np.full(int(n), -1, dtype=np.int64) for s in SLOTS}
        for start in range(0, int(n), CHUNK):
            sl = slice(start, min(start + CHUNK, int(n)))
            part = self._sample_chunk(codes[sl], draws[sl])
            for s in SLOTS:
                out[s][sl] = part[s]
        return out

    def _choose(self, cands: np.ndarray, allowed: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Per row, the uniform-at-random allowed candidate (u in [0,1) picks it), or -1."""
        if cands.size == 0:
            return np.full(u.shape[0], -1, dtype=np.int64)
        count = allowed.sum(axis=1)
        k = np.minimum((u * count).astype(np.int64), np.maximum(count - 1, 0))
        pos = np.argmax(np.cumsum(allowed, axis=1, dtype=np.int32) > k[:, None], axis=1)
        return np.where(count > 0, cands[pos], -1)

    def _free_of_conflict(self, chosen: list[np.ndarray], cands: np.ndarray) -> np.ndarray:
        """Bool (rows, candidates): no conflict with any asset already chosen in the row."""
        rows = chosen[0].shape[0] if chosen else 0
        free = np.ones((rows, cands.size), dtype=bool)
        for ch in chosen:
            worn = ch >= 0
            if worn.any() and cands.size:
                free[worn] &= ~self.conflict[np.ix_(ch[worn], cands)]
        return free

    def _sample_chunk(self, codes: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        m = codes.shape[0]
        p = self.config.probabilities

        def ok(cands: np.ndarray) -> np.ndarray:  # (m, len(cands)): gender fit per row
            return self.ok[:, cands][codes]

        res = {s: np.full(m, -1, dtype=np.int64) for s in SLOTS}
        has_op = ok(self.one_pieces).any(axis=1)
        has_pair = self.usable_top[codes].any(axis=1)
        use_op = has_op & ((u[:, 0] < p["one_piece"]) | ~has_pair)
        res["one_piece"] = np.where(use_op, self._choose(self.one_pieces, ok(self.one_pieces), u[:, 1]), -1)
        top = self._choose(self.tops, self.usable_top[codes], u[:, 1])
        res["top"] = np.where(use_op, -1, top)
        two = res["top"] >= 0
        bottom_ok = ok(self.bottoms) & self._free_of_conflict([res["top"]], self.bottoms)
        res["bottom"] = np.where(two, self._choose(self.bottoms, bottom_ok, u[:, 2]), -1)
        chosen = [res["one_piece"], res["top"], res["bottom"]]
        gloved = np.zeros((m, 2), dtype=bool)  # left, right
        col = 3
        for cat in OPTIONAL:
            cands = self.by_category[cat]
            wear = u[:, col] < p[cat]
            allowed = ok(cands) & wear[:, None]
            if self.is_garment[cands].any():  # meshes have no UV coverage to conflict
                allowed &= self._free_of_conflict(chosen, cands)
            if cat in ("bracelet", "ring"):
                side = self.side[cands]
                needs_left = (side == 1) | (side == 3)
                needs_right = (side == 2) | (side == 3)
                allowed &= ~(needs_left[None, :] & gloved[:, :1]) & ~(needs_right[None, :] & gloved[:, 1:])
            pick = self._choose(cands, allowed, u[:, col + 1])
            col += 2
            if cat in SIDED:
                side = np.where(pick >= 0, self.side[np.maximum(pick, 0)], 0)
                left, right = (side == 1) | (side == 3), (side == 2) | (side == 3)
                res[f"{cat}_left"] = np.where(left, pick, -1)
                res[f"{cat}_right"] = np.where(right, pick, -1)
                if cat == "gloves":
                    gloved = np.stack([left, right], axis=1)
                chosen.append(pick)
            else:
                res[cat] = pick
        return res

    def sample(self, n: int, rng: np.random.Generator, genders=None):
        """A ``pyarrow.Table``: ``outfit`` (int64 row), ``gender`` (string, null if not given)
        and one string column of asset ids per slot of :data:`SLOTS` (null when empty)."""
        import pyarrow as pa

        idx = self.sample_indices(n, rng, genders)
        codes = gender_codes(genders, int(n))
        gender_col = np.array([*GENDERS, None], dtype=object)[codes]
        cols = {"outfit": pa.array(np.arange(int(n), dtype=np.int64)), "gender": pa.array(gender_col, pa.string())}
        names = np.array([*self.ids, None], dtype=object)  # index -1 -> None
        for s in SLOTS:
            cols[s] = pa.array(names[idx[s]], pa.string())
        return pa.table(cols, schema=outfit_schema())


def outfit_schema():
    """Arrow schema of an outfit table."""
    import pyarrow as pa

    return pa.schema([("outfit", pa.int64()), ("gender", pa.string()), *((s, pa.string()) for s in SLOTS)])


def sample_outfits(
    library: Library, n: int, rng: np.random.Generator, genders=None, config: OutfitConfig | None = None
):
    """``n`` outfits from ``library`` as a ``pyarrow.Table`` (see :meth:`OutfitSampler.sample`).
    ``genders``: None, one gender for all rows, or an array (n,) of male/female/neutral/None."""
    return OutfitSampler.from_library(library, config).sample(n, rng, genders)


@dataclass
class OutfitTableResult:
    """What :func:`write_outfit_table` wrote: path, rows, and how often each slot is filled."""

    path: Path | None  # None: not written, the rows are in ``table``
    rows: int
    slot_counts: dict[str, int]
    metadata: dict
    table: Any = field(default=None, repr=False, compare=False)


def read_identity_genders(path: str | os.PathLike) -> np.ndarray:
    """The ``gender`` column of an identity table (Parquet, CSV or JSONL, e.g. from
    ``assetkit sample-identities``), object (n,) of str/None, one outfit per identity."""
    import pyarrow as pa

    from ..errors import MissingKey, UnreadableFile

    path = Path(path)
    try:
        suffix = path.suffix.lower()
        if suffix in (".csv",):
            import pyarrow.csv as pcsv

            table = pcsv.read_csv(path, convert_options=pcsv.ConvertOptions(column_types={"gender": pa.string()}))
        elif suffix in (".jsonl", ".ndjson"):
            import pyarrow.json as pjson

            table = pjson.read_json(path)
        else:
            import pyarrow.parquet as pq

            table = pq.read_table(path, columns=["gender"])
    except FileNotFoundError:
        raise UnreadableFile("identity table does not exist", path=path) from None
    except (pa.ArrowException, OSError, KeyError) as exc:
        if "gender" in str(exc) and not isinstance(exc, OSError):
            raise MissingKey("identity table has no 'gender' column", path=path) from None
        raise UnreadableFile(f"identity table cannot be read ({exc})", path=path) from None
    if "gender" not in table.column_names:
        raise MissingKey("identity table has no 'gender' column", path=path)
    return np.array(table.column("gender").to_pylist(), dtype=object)


def write_outfit_table(
    library: Library,
    n: int | None,
    seed: int,
    out: str | os.PathLike | None,
    config: OutfitConfig | None = None,
    gender: str | None = None,
    fmt: str | None = None,
    identities: str | os.PathLike | None = None,
) -> OutfitTableResult:
    """Sample outfits with ``seed`` and write them with provenance (``table = clothing``).

    ``identities``: an identity table; one outfit per row, fitted to its ``gender`` column
    (``n`` must then be None or equal its row count; ``gender`` must be None)."""
    from ..hashing import sha256_file
    from ..schema import TABLE_SCHEMA_VERSIONS
    from ..tables import table_metadata, with_provenance, write_table

    config = config or OutfitConfig()
    params: dict = {"gender": gender, "probabilities": dict(sorted(config.probabilities.items()))}
    genders: str | np.ndarray | None = gender
    if identities is not None:
        if gender is not None:
            raise BadArgument("give either a gender for every row or an identity table, not both")
        identity_genders = read_identity_genders(identities)
        if n is not None and n != len(identity_genders):
            raise BadArgument(
                f"--n {n} differs from the {len(identity_genders)} rows of the identity table", path=Path(identities)
            )
        n = len(identity_genders)
        genders = identity_genders
        params["identities_sha256"] = sha256_file(Path(identities))
    if n is None:
        raise BadArgument("give the number of outfits (or an identity table)")
    params["n"] = int(n)
    table = sample_outfits(library, n, np.random.default_rng(seed), genders, config)
    counts = {s: int(table.num_rows - table.column(s).null_count) for s in SLOTS}
    meta = table_metadata(
        table="clothing",
        schema_version=TABLE_SCHEMA_VERSIONS["clothing"],
        parameters=dict(sorted(params.items())),
        seed=int(seed),
        library_content_hash=library.content_hash(),
        extra={"slot_counts": counts},
    )
    if out is None:
        return OutfitTableResult(None, table.num_rows, counts, meta, with_provenance(table, meta))
    path = write_table(Path(out), table, meta, fmt)
    return OutfitTableResult(Path(path), table.num_rows, counts, meta)
