"""Sampling identities: a gender, a neutral-space body shape and a face identity per row.

Genders: :func:`allocate_genders` splits N into the ``gender_mix`` proportions exactly as
far as integers allow (largest remainder: floor each quota, then give the leftover rows to the
largest fractional parts, ties in male, female, neutral order), and a seeded permutation
orders them. So ``--n 300`` with the default 1:1:1 mix gives exactly 100 of each, not a
binomial spread.

Body: ``β_g ~ N(0, body_sd² I)`` (K_g) for male and female, mapped to neutral betas with the
library's body transfer fit (``o_g + β_g · M_g``); ``β_n ~ N(0, body_sd² I)`` (K_n) for
neutral. Face: ``mean_g + L_g z``, z ~ N(0, I), with the gender's Gaussian (the combined one
for neutral), ``L_g`` its Cholesky factor.

Draws happen per block of :data:`BATCH_ROWS` rows, per gender group, in a fixed order from
one generator, so the same library fits, arguments and seed give the same rows, and the
writer (:class:`assetkit.tables.TableWriter`) the same bytes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BadArgument
from ..library import Library
from ..schema import TABLE_SCHEMA_VERSIONS
from ..tables import TableWriter, format_from_path, table_metadata
from .face_gaussians import COMBINED
from .store import load_body_fit, load_face_fit

GENDERS = ("male", "female", "neutral")
BATCH_ROWS = 1 << 14
TABLE = "identities"


def allocate_genders(n: int, mix: Sequence[float] | np.ndarray = (1, 1, 1)) -> np.ndarray:
    """Row counts (3,) int64 for male, female, neutral: ``n`` split by ``mix``, largest remainder."""
    weights = parse_mix(mix)
    if n < 0:
        raise BadArgument(f"n must be >= 0, got {n}")
    quota = n * weights / weights.sum()
    counts = np.floor(quota).astype(np.int64)
    left = n - int(counts.sum())
    order = np.argsort(-(quota - counts), kind="stable")
    counts[order[:left]] += 1
    return counts


def parse_mix(mix: Sequence[float] | np.ndarray | str) -> np.ndarray:
    """``gender_mix`` as a (3,) float array; accepts ``"m,f,n"``. Weights >= 0, not all zero."""
    if isinstance(mix, str):
        try:
            mix = [float(x) for x in mix.split(",")]
        except ValueError:
            raise BadArgument(
                f"gender mix {mix!r} is not three comma-separated numbers (male,female,neutral)"
            ) from None
    arr = np.asarray(mix, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.isfinite(arr).all() or (arr < 0).any() or arr.sum() <= 0:
        shown = ",".join(f"{x:g}" for x in arr)
        raise BadArgument(f"gender mix {shown} must be three weights >= 0 (male, female, neutral), not all zero")
    return arr


def identities_schema(body_betas: int, face_dims: int):
    """The ``pyarrow`` schema of an identities table (fixed-size float32 lists)."""
    import pyarrow as pa

    return pa.schema(
        [
            pa.field("identity_id", pa.int64(), nullable=False),
            pa.field("gender", pa.string(), nullable=False),
            pa.field("body_betas", pa.list_(pa.float32(), body_betas), nullable=False),
            pa.field("face_identity", pa.list_(pa.float32(), face_dims), nullable=False),
            pa.field("body_fit", pa.string(), nullable=False),
            pa.field("face_fit", pa.string(), nullable=False),
        ]
    )


@dataclass
class IdentitySampler:
    """The library's two fits, ready to draw from."""

    body_fit_hash: str
    face_fit_hash: str
    offsets: dict[str, np.ndarray]  # male/female -> (K_n,)
    matrices: dict[str, np.ndarray]  # male/female -> (K_g, K_n)
    neutral_betas: int
    means: dict[str, np.ndarray]  # male/female/neutral -> (D,)
    factors: dict[str, np.ndarray]  # male/female/neutral -> (D, D) lower Cholesky

    @classmethod
    def from_library(cls, library: Library) -> IdentitySampler:
        body, face = load_body_fit(library), load_face_fit(library)
        b, f = body.fit, face.fit
        source = {"male": "male", "female": "female", "neutral": COMBINED}
        return cls(
            body.fit_hash,
            face.fit_hash,
            {g: t.offset for g, t in b.genders.items()},
            {g: t.matrix for g, t in b.genders.items()},
            b.neutral_betas,
            {g: f.fits[k].mean for g, k in source.items()},
            {g: np.linalg.cholesky(f.fits[k].covariance) for g, k in source.items()},
        )

    @property
    def max_body_inputs(self) -> int:
        """Normal draws one identity's body needs at most (the widest gendered or neutral basis)."""
        return max([self.neutral_betas, *(m.shape[0] for m in self.matrices.values())])

    def draw(
        self, codes: np.ndarray, z_body: np.ndarray, z_face: np.ndarray, body_sd: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Identities from given standard normals: ``codes`` (m,) gender codes (0 male, 1 female,
        2 neutral), ``z_body`` (m, :attr:`max_body_inputs`), ``z_face`` (m, D). Returns neutral
        ``body_betas`` (m, K_n) and ``face_identity`` (m, D), float64 — the same maps as
        :meth:`batches`, for callers that bring their own randomness (render recipes)."""
        m = codes.shape[0]
        body = np.empty((m, self.neutral_betas))
        face = np.empty((m, self.face_dims))
        for c, g in enumerate(GENDERS):
            idx = np.flatnonzero(codes == c)
            if g == "neutral":
                body[idx] = body_sd * z_body[idx, : self.neutral_betas]
            else:
                body[idx] = self.offsets[g] + (body_sd * z_body[idx, : self.matrices[g].shape[0]]) @ self.matrices[g]
            face[idx] = self.means[g] + z_face[idx] @ self.factors[g].T
        return body, face

    @property
    def face_dims(self) -> int:
        return int(self.means["male"].shape[0])

    def schema(self):
        return identities_schema(self.neutral_betas, self.face_dims)

    def batches(self, n: int, rng: np.random.Generator, gender_mix=(1, 1, 1), body_sd: float = 1.0) -> Iterator:
        """Yield ``pyarrow.RecordBatch`` blocks of at most :data:`BATCH_ROWS` rows, ``n`` in all."""
        import pyarrow as pa

        if not (np.isfinite(body_sd) and body_sd >= 0):
            raise BadArgument(f"body_sd must be a finite number >= 0, got {body_sd}")
        counts = allocate_genders(n, gender_mix)
        codes = rng.permutation(np.repeat(np.arange(3, dtype=np.int8), counts))
        k_n, d = self.neutral_betas, self.face_dims
        schema = self.schema()
        names = pa.array(GENDERS)
        for start in range(0, n, BATCH_ROWS):
            block = codes[start : start + BATCH_ROWS]
            m = block.size
            body = np.empty((m, k_n), dtype=np.float64)
            face = np.empty((m, d), dtype=np.float64)
            groups = [(g, np.flatnonzero(block == c)) for c, g in enumerate(GENDERS)]
            for g, idx in groups:
                if g == "neutral":
                    body[idx] = body_sd * rng.standard_normal((idx.size, k_n))
                else:
                    z = body_sd * rng.standard_normal((idx.size, self.matrices[g].shape[0]))
                    body[idx] = self.offsets[g] + z @ self.matrices[g]
            for g, idx in groups:
                z = rng.standard_normal((idx.size, d))
                face[idx] = self.means[g] + z @ self.factors[g].T
            cols = [
                pa.array(np.arange(start, start + m, dtype=np.int64)),
                names.take(pa.array(block)),
                pa.FixedSizeListArray.from_arrays(pa.array(body.astype(np.float32).reshape(-1)), k_n),
                pa.FixedSizeListArray.from_arrays(pa.array(face.astype(np.float32).reshape(-1)), d),
                pa.array([self.body_fit_hash] * m, pa.string()),
                pa.array([self.face_fit_hash] * m, pa.string()),
            ]
            yield pa.RecordBatch.from_arrays(cols, schema=schema)


def _rng(rng_or_seed) -> tuple[np.random.Generator, int | None]:
    if isinstance(rng_or_seed, np.random.Generator):
        return rng_or_seed, None
    try:
        seed = int(rng_or_seed)
    except (TypeError, ValueError):
        raise BadArgument(f"seed must be an integer or a numpy Generator, got {rng_or_seed!r}") from None
    if seed < 0:
        raise BadArgument(f"seed must be >= 0, got {seed}")
    return np.random.default_rng(seed), seed


def sample_identities(library: Library, n: int, rng_or_seed=0, gender_mix=(1, 1, 1), body_sd: float = 1.0):
    """``n`` identities as a ``pyarrow.Table`` (schema: :func:`identities_schema`).

    Columns: ``identity_id`` (0..n-1), ``gender``, ``body_betas`` (K_n float32, neutral space),
    ``face_identity`` (D float32), ``body_fit`` and ``face_fit`` (the fits' hashes). Raises
    :class:`assetkit.errors.LibraryError` when the library has no fits yet.
    """
    import pyarrow as pa

    sampler = IdentitySampler.from_library(library)
    rng, _ = _rng(rng_or_seed)
    batches = list(sampler.batches(n, rng, gender_mix, body_sd))
    return pa.Table.from_batches(batches, schema=sampler.schema())


@dataclass(frozen=True)
class SampleResult:
    """What :func:`write_identities` wrote: path, row counts per gender, the table's metadata."""

    path: Path | None  # None: not written, the rows are in ``table``
    rows: int
    counts: dict[str, int]
    metadata: dict
    table: Any = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        path = None if self.path is None else str(self.path)
        return {"path": path, "rows": self.rows, "counts": self.counts, "metadata": self.metadata}


def write_identities(
    library: Library,
    out: str | Path | None,
    n: int,
    seed: int = 0,
    gender_mix=(1, 1, 1),
    body_sd: float = 1.0,
    fmt: str | None = None,
    progress=None,
) -> SampleResult:
    """Sample ``n`` identities and write them (Parquet/CSV/JSONL) atomically with provenance."""
    from ..progress import NULL_PROGRESS

    if n < 1:
        raise BadArgument(f"--n must be at least 1, got {n}")
    progress = progress or NULL_PROGRESS
    mix = parse_mix(gender_mix)
    sampler = IdentitySampler.from_library(library)
    rng, used_seed = _rng(seed)
    counts = allocate_genders(n, mix)
    meta = table_metadata(
        table=TABLE,
        schema_version=TABLE_SCHEMA_VERSIONS[TABLE],
        parameters={"n": n, "gender_mix": [float(x) for x in mix], "body_sd": float(body_sd)},
        seed=used_seed,
        library_content_hash=library.content_hash(),
        extra={
            "fits": {"body_transfer": sampler.body_fit_hash, "face_gaussians": sampler.face_fit_hash},
            "counts": {g: int(c) for g, c in zip(GENDERS, counts, strict=True)},
            "body_betas": sampler.neutral_betas,
            "face_dims": sampler.face_dims,
            "gender_allocation": "largest remainder, then a seeded permutation",
        },
    )
    out = None if out is None else Path(out)
    with (
        TableWriter(out, sampler.schema(), None if out is None else format_from_path(out, fmt)) as writer,
        progress.task("identities", total=n, unit="row") as task,
    ):
        for batch in sampler.batches(n, rng, mix, body_sd):
            writer.write(batch)
            task.advance(batch.num_rows)
        writer.finish(meta)
    return SampleResult(out, n, meta["counts"], meta, writer.table)
