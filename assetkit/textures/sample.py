"""Sampling face/body texture pairs with their colour adjustment (``sample-textures``).

Per row: a face texture, uniformly (or, with ``stratify="monk"``, a Monk bucket uniformly
among those present, then a face uniformly within it); then a body texture by filtered
sampling (:func:`assetkit.textures.match.filtered_choice`); then the CIELAB transfer that
makes the body's tone the face's (:mod:`assetkit.textures.transfer`). Everything is vectorised
over rows; the only Python loops run over gender groups and Monk buckets.

With ``face_genders`` (one identity gender per row, e.g. from the identity sampler) faces are
drawn among those compatible with that gender, and the body must be compatible with the
identity's gender (or the face's, when the identity is neutral).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import BadArgument, EmptyLibrary
from ..library import Library
from ..tables import path_field
from .delta import delta, metric_column, validate_metric
from .index import TextureIndex, load_index
from .match import (
    CHUNK_ROWS,
    LABELLED,
    check_max_delta,
    compatible_codes,
    filtered_choice,
    gender_codes,
    gender_compatible,
    search_distances,
)
from .transfer import ADJUST_SPACE, lab_transfer

TABLE_KIND = "texture_samples"
STRATIFY = (None, "monk")
FILE_ROLES = ("albedo", "normal", "displacement", "bump", "mask")


N_UNIFORMS = 3  # face, body, Monk bucket: the uniforms one row consumes when given explicitly


def _choose_faces(
    index: TextureIndex,
    faces: np.ndarray,
    genders: np.ndarray | None,
    n: int,
    rng: np.random.Generator,
    stratify: str | None,
    u: np.ndarray | None = None,
) -> np.ndarray:
    """Row indices (into the index) of the face texture of each of ``n`` rows.

    With ``u`` (n, 3) uniforms, column 0 picks the face and column 2 the Monk bucket instead
    of draws from ``rng``."""
    out = np.empty(n, dtype=np.int64)
    groups = (
        [("", np.arange(n))]
        if genders is None
        else [(g, np.flatnonzero(genders == g)) for g in sorted(set(genders.tolist()))]
    )
    for g, rows in groups:
        pool = faces
        if g:
            ok = gender_compatible(np.array([g]), index.gender[faces])[0]
            pool = faces[ok] if ok.any() else faces
        if stratify == "monk":
            buckets = np.unique(index.monk[pool])
            if u is None:
                pick_bucket = buckets[rng.integers(buckets.size, size=rows.size)]
                uf = rng.random(rows.size)
            else:
                pick_bucket = buckets[np.minimum((u[rows, 2] * buckets.size).astype(np.int64), buckets.size - 1)]
                uf = u[rows, 0]
            for b in buckets:
                sel = pick_bucket == b
                members = pool[index.monk[pool] == b]
                out[rows[sel]] = members[np.minimum((uf[sel] * members.size).astype(np.int64), members.size - 1)]
        elif u is None:
            out[rows] = pool[rng.integers(pool.size, size=rows.size)]
        else:
            out[rows] = pool[np.minimum((u[rows, 0] * pool.size).astype(np.int64), pool.size - 1)]
    return out


def sample_skin(
    library_or_index: Library | TextureIndex,
    n: int | np.ndarray | None = None,
    *,
    face_genders: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
    max_delta: float | None = None,
    metric: str = "redmean",
    stratify: str | None = None,
    uniforms: np.ndarray | None = None,
    strings: bool = True,
) -> dict:
    """Sample ``n`` face/body texture pairs (``n = len(face_genders)`` when genders are given;
    an array in place of ``n`` is taken as ``face_genders``).

    Returns a dict of arrays, one entry per row: ``sample_id``; ``face_texture``,
    ``body_texture`` (ids), ``face_gender``, ``body_gender``; ``delta_c`` (the metric's
    difference, float64) and ``within_bound``, ``gender_match`` (bool); ``face_monk``,
    ``body_monk``; ``adjust_scale``/``adjust_offset`` (n, 3) float64 per CIELAB channel
    (L*, a*, b*), applied as ``Lab' = scale * Lab + offset`` to the body albedo in
    ``adjust_space`` ("CIELAB-D65", computed from linear sRGB); and per map role
    ``face_<role>``/``body_<role>`` file paths relative to the library root ("" if absent);
    ``face_row``/``body_row`` the chosen textures' rows of the index (for :func:`string_sources`).

    ``uniforms`` (n, :data:`N_UNIFORMS`) in [0, 1) replaces every draw from ``rng`` (render
    recipes pass counter-based per-identity uniforms, so one row can be regenerated alone).
    ``strings=False`` leaves out the per-row string entries (texture ids, genders,
    ``adjust_space`` and the file paths): a caller that takes those columns from
    :func:`string_sources` by ``face_row``/``body_row`` is spared a (n, longest path) unicode
    array per entry (about 1.5 KB a row over the ten file roles).
    """
    if face_genders is None and n is not None and not isinstance(n, (int, np.integer)):
        n, face_genders = None, n  # sample_skin(library, genders, rng=...) reads naturally too
    validate_metric(metric)
    max_delta = check_max_delta(max_delta, metric)
    if stratify not in STRATIFY:
        raise BadArgument(f"unknown stratification {stratify!r}; expected one of: none, monk")
    index = library_or_index if isinstance(library_or_index, TextureIndex) else load_index(library_or_index)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    genders = None
    if face_genders is not None:
        genders = np.asarray(face_genders).astype(str)
        if n is not None and n != genders.size:
            raise BadArgument(f"n={n} but {genders.size} face genders were given")
        n = genders.size
    if not isinstance(n, (int, np.integer)) or n < 0:
        raise BadArgument(f"the number of samples must be >= 0, got {n}")
    n = int(n)
    faces, bodies = index.rows("face"), index.rows("body")
    if faces.size == 0 or bodies.size == 0:
        raise EmptyLibrary(
            f"sampling needs face and body textures; the library has {faces.size} face and "
            f"{bodies.size} body texture(s)",
            path=index.library_root,
        )
    if uniforms is not None:
        uniforms = np.asarray(uniforms, dtype=np.float64)
        if uniforms.shape != (n, N_UNIFORMS):
            raise BadArgument(f"skin uniforms must have shape ({n}, {N_UNIFORMS}), got {uniforms.shape}")
    face_rows = _choose_faces(index, faces, genders, n, rng, stratify, uniforms)
    # The body must suit the identity's gender; a neutral identity defers to the face's label.
    eff = index.gender[face_rows].astype(str) if n else np.empty(0, dtype=str)
    if genders is not None:
        eff = np.where(np.isin(genders, LABELLED), genders, eff)
    u = rng.random(n) if uniforms is None else uniforms[:, 1]
    values = getattr(index, metric_column(metric))
    body_pick = np.empty(n, dtype=np.int64)
    delta_c = np.empty(n, dtype=np.float64)
    within = np.empty(n, dtype=bool)
    gmatch = np.empty(n, dtype=bool)
    bvals = values[bodies]
    fcodes, bcodes = gender_codes(eff), gender_codes(index.gender[bodies])
    # CIEDE2000 through colour-science makes many float64 temporaries: smaller blocks.
    chunk = CHUNK_ROWS if metric == "redmean" else CHUNK_ROWS // 8
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        d, bound_of = search_distances(values[face_rows[s:e]], bvals, metric)
        allowed = compatible_codes(fcodes[s:e], bcodes)
        choice, within[s:e], gmatch[s:e] = filtered_choice(d, allowed, bound_of(max_delta), u[s:e])
        body_pick[s:e] = choice
    body_rows = bodies[body_pick]
    # Recorded in float64 whatever precision the search used.
    delta_c[:] = delta(values[face_rows], values[body_rows], metric) if n else delta_c
    scale, offset = lab_transfer(
        index.lab_mean[face_rows], index.lab_std[face_rows], index.lab_mean[body_rows], index.lab_std[body_rows]
    )
    out = {
        "sample_id": np.arange(n, dtype=np.int64),
        "delta_c": delta_c,
        "within_bound": within,
        "gender_match": gmatch,
        "face_monk": index.monk[face_rows],
        "body_monk": index.monk[body_rows],
        "adjust_scale": scale,
        "adjust_offset": offset,
    }
    if strings:
        out["face_texture"], out["body_texture"] = index.ids[face_rows], index.ids[body_rows]
        out["face_gender"], out["body_gender"] = index.gender[face_rows], index.gender[body_rows]
        out["adjust_space"] = np.full(n, ADJUST_SPACE)
        for role in FILE_ROLES:
            out[f"face_{role}"] = index.files[role][face_rows]
            out[f"body_{role}"] = index.files[role][body_rows]
    out["face_row"], out["body_row"] = face_rows, body_rows  # index rows (not columns of the table)
    return out


def samples_schema():
    import pyarrow as pa

    v3 = pa.list_(pa.float32(), 3)
    fields = [
        pa.field("sample_id", pa.int64()),
        pa.field("face_texture", pa.string()),
        pa.field("body_texture", pa.string()),
        pa.field("face_gender", pa.string()),
        pa.field("body_gender", pa.string()),
        pa.field("delta_c", pa.float64()),
        pa.field("within_bound", pa.bool_()),
        pa.field("gender_match", pa.bool_()),
        pa.field("face_monk", pa.int8()),
        pa.field("body_monk", pa.int8()),
        pa.field("adjust_space", pa.string()),
        pa.field("adjust_scale", v3),
        pa.field("adjust_offset", v3),
    ]
    fields += [path_field(f"{side}_{role}") for side in ("face", "body") for role in FILE_ROLES]
    return pa.schema(fields)


def string_column(values):
    """A string column; an absent value ("" in the index) becomes null, as in every table.
    Built from buffers: ``pa.array`` would import pandas (:mod:`assetkit.arrow_arrays`)."""
    from ..arrow_arrays import strings

    return strings(np.asarray(values).astype(str).tolist(), empty_as_null=True)


def string_sources(index: TextureIndex) -> dict[str, tuple[str, Any]]:
    """Per string column of :func:`samples_schema` that names a texture's property (all but
    ``adjust_space``): ``(side, column over the index's rows)``, side ``"face"`` or ``"body"``,
    the column a ``pyarrow`` string array ("" as null, as :func:`string_column`). A caller
    holding :func:`sample_skin`'s ``face_row``/``body_row`` takes its columns from these (built
    once per index) instead of converting every row's strings."""
    out: dict[str, tuple[str, Any]] = {}
    texture, gender = string_column(index.ids), string_column(index.gender)
    files = {role: string_column(index.files[role]) for role in FILE_ROLES}
    for side in ("face", "body"):
        out[f"{side}_texture"] = (side, texture)
        out[f"{side}_gender"] = (side, gender)
        for role in FILE_ROLES:
            out[f"{side}_{role}"] = (side, files[role])
    return out


def samples_table(samples: dict):
    """The samples of :func:`sample_skin` as a ``pyarrow.Table`` (:func:`samples_schema`)."""
    import pyarrow as pa

    schema = samples_schema()
    cols = []
    for f in schema:
        v = samples[f.name]
        if pa.types.is_fixed_size_list(f.type):
            flat = pa.array(np.ascontiguousarray(v, dtype=np.float32).reshape(-1), type=pa.float32())
            cols.append(pa.FixedSizeListArray.from_arrays(flat, 3))
        elif f.type == pa.string():
            cols.append(string_column(v))
        else:
            cols.append(pa.array(np.asarray(v), type=f.type))
    return pa.Table.from_arrays(cols, schema=schema)


def summarise_samples(samples: dict) -> dict:
    """Counts the table's metadata records: rows, share within bound, gender matches, Monk mix."""
    n = int(samples["sample_id"].size)
    monk, counts = np.unique(samples["face_monk"], return_counts=True)
    return {
        "rows": n,
        "within_bound": int(np.count_nonzero(samples["within_bound"])),
        "gender_match": int(np.count_nonzero(samples["gender_match"])),
        "face_monk_counts": {str(int(m)): int(c) for m, c in zip(monk, counts, strict=True)},
        "mean_delta_c": float(samples["delta_c"].mean()) if n else 0.0,
    }


def write_samples(
    library: Library,
    out,
    *,
    n: int,
    seed: int = 0,
    max_delta: float | None = None,
    metric: str = "redmean",
    stratify: str | None = None,
    fmt: str | None = None,
) -> dict:
    """Sample ``n`` rows with ``seed`` and write them to ``out`` with provenance metadata.

    Same library, arguments and seed give byte-identical files. Returns the summary
    (``path``, ``rows``, ``within_bound``, ... as recorded in the table's metadata). With
    ``out=None`` nothing is written: ``path`` is None and ``table`` holds the ``pyarrow.Table``.
    """
    from ..schema import TABLE_SCHEMA_VERSIONS
    from ..tables import table_metadata, with_provenance, write_table

    if n < 1:
        raise BadArgument(f"--n must be at least 1, got {n}")
    validate_metric(metric)
    bound = check_max_delta(max_delta, metric)
    samples = sample_skin(
        library, n, rng=np.random.default_rng(seed), max_delta=bound, metric=metric, stratify=stratify
    )
    summary = summarise_samples(samples)
    params = {
        "n": n,
        "max_delta": bound,
        "metric": metric,
        "stratify": stratify or "none",
        "paths_relative_to": "library root",
    }
    meta = table_metadata(
        table=TABLE_KIND,
        schema_version=TABLE_SCHEMA_VERSIONS["texture_samples"],
        parameters=params,
        seed=seed,
        library_content_hash=library.content_hash(),
        extra={"summary": summary},
    )
    if out is None:
        return {
            "path": None,
            **summary,
            "parameters": params,
            "seed": seed,
            "table": with_provenance(samples_table(samples), meta),
        }
    path = write_table(out, samples_table(samples), meta, fmt)
    return {"path": str(path), **summary, "parameters": params, "seed": seed}
