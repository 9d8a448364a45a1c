"""Composing recipe rows from the pose, identity, skin and outfit samplers.

Row ``r`` belongs to identity ``r // F`` (``F`` frames per identity) as its frame ``r % F``.
Every random decision comes from counter-based uniforms (:mod:`assetkit.rng`):

- identity ``i``: gender from an exact allocation of the identities into the mix (largest
  remainder, then a permutation seeded by the table seed); body shape and face identity from
  normals of stream ``identity``; skin (face texture, body texture by ΔC-filtered matching, and
  the colour adjustment) from stream ``skin``; outfit from stream ``outfit`` (or, with
  ``outfit_per_frame``, per row);
- row ``r``: pose frame, hands, expression and mirroring from stream ``row`` — its ``seed``
  column; environment from stream ``environment`` and camera from stream ``camera``;
- identity ``i``: hair (assets and colour) from stream ``hair``.

So any row range, even one row, is computed without the others: :meth:`RecipeSampler.rows`
over ``[a, b)`` gives exactly the rows a full run writes there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..arrow_arrays import fixed_float32, from_numpy, repeat_string, strings, take
from ..errors import BadArgument, EmptyLibrary
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..rng import derive_seeds, normals, seed_column, uniforms
from .params import RecipeParams

GENDERS = ("male", "female", "neutral")


def identity_genders(params: RecipeParams) -> np.ndarray:
    """(identities,) int8 gender codes: exact proportions of the mix, permuted by the seed."""
    from ..identity.sample import allocate_genders, parse_mix

    counts = allocate_genders(params.identities, parse_mix(params.gender_mix))
    rng = np.random.default_rng(np.random.SeedSequence([params.seed, 0x6E6465]))  # "gender" stream
    return rng.permutation(np.repeat(np.arange(3, dtype=np.int8), counts))


class RecipeSampler:
    """The four samplers of a library, loaded once; :meth:`rows` builds row ranges."""

    def __init__(self, library: Library, params: RecipeParams, progress: ProgressSink = NULL_PROGRESS):
        from ..clothing.outfits import OutfitConfig, OutfitSampler
        from ..errors import LibraryError
        from ..identity.sample import IdentitySampler
        from ..poses.sample import PoseSampleParams, PoseSampler
        from ..textures.index import load_index
        from ..textures.match import check_max_delta
        from ..textures.sample import samples_schema, string_sources

        params.validate()
        self.library, self.params = library, params
        self.pose = PoseSampler(
            library, PoseSampleParams(**{**params.pose.__dict__, "n": 1, "seed": params.seed}), progress
        )
        try:
            self.identity = IdentitySampler.from_library(library)
        except LibraryError as exc:
            raise EmptyLibrary(
                f"{exc.message}; render recipes need the identity fits (`assetkit identity fit-body` and `fit-face`)",
                path=library.root,
            ) from None
        self.skin_index = load_index(library)
        self.max_delta = check_max_delta(params.max_delta, params.metric)
        config = (
            OutfitConfig()
            if params.outfit_probabilities is None
            else OutfitConfig().with_overrides(params.outfit_probabilities)
        )
        self.outfits = OutfitSampler.from_library(library, config)
        self.genders = identity_genders(params)
        self._schema: Any = None
        self._skin_schema = samples_schema()
        self._skin_strings = string_sources(self.skin_index)
        self._outfit_files = _outfit_file_tables(self.outfits)
        # Arrow arrays the columns take from (built once, not per chunk)
        self._genders = _strings(GENDERS)
        self._outfit_ids = _strings([*self.outfits.ids, None])
        if params.scene_columns:
            from ..environments.catalog import read_catalog as read_env
            from ..environments.sample import EnvSampler
            from ..hair.catalog import read_catalog as read_hair
            from ..hair.sample import HairSampler

            self.env = EnvSampler.from_library(library, params.scene.environment)
            self.hair = HairSampler.from_library(library, params.scene.hair)
            # read once: the file tables and every shard's metadata use them
            self._env_entries, self._hair_entries = read_env(library).entries, read_hair(library).entries
            self._scene_files = _scene_file_tables(self._env_entries, self._hair_entries, self.env, self.hair)
            self._env_ids = _strings([*self.env.ids, None])
            self._hair_ids = {k: _strings([*v, None]) for k, v in self.hair.ids.items()}

    # --- schema -------------------------------------------------------------------------
    def schema(self):
        """The table's Arrow schema (built on first use, then the same object for every chunk)."""
        if self._schema is None:
            self._schema = self._build_schema()
        return self._schema

    def _build_schema(self):
        import pyarrow as pa

        from ..clothing.outfits import SLOTS

        id_fields = [
            pa.field("sample_id", pa.int64()),
            pa.field("identity_id", pa.int64()),
            pa.field("frame_in_identity", pa.int32()),
            pa.field("gender", pa.string()),
            pa.field("seed", pa.int64()),
            pa.field("identity_seed", pa.int64()),
            pa.field("body_betas", pa.list_(pa.float32(), self.identity.neutral_betas)),
            pa.field("face_identity", pa.list_(pa.float32(), self.identity.face_dims)),
            pa.field("body_fit", pa.string()),
            pa.field("face_fit", pa.string()),
        ]
        from ..tables import path_field

        skin = [f.with_name("skin_" + f.name) for f in self._skin_schema if f.name != "sample_id"]
        outfit = [pa.field("outfit_" + s, pa.string()) for s in SLOTS]
        outfit += [path_field(name) for name in self._outfit_files]
        pose = [f for f in self.pose.schema("pose_") if f.name != "pose_sample_id"]
        return pa.schema(id_fields + skin + outfit + pose + (scene_fields() if self.params.scene_columns else []))

    # --- rows ---------------------------------------------------------------------------
    def _identity_block(self, ids: np.ndarray) -> dict:
        """Identity-level draws for the unique identities ``ids`` (m,)."""
        from ..textures.sample import N_UNIFORMS as SKIN_U
        from ..textures.sample import sample_skin

        p = self.params
        codes = self.genders[ids]
        seeds = derive_seeds(p.seed, "identity", ids)
        kb = self.identity.max_body_inputs
        z = normals(seeds, kb + self.identity.face_dims)
        body, face = self.identity.draw(codes, z[:, :kb], z[:, kb:], p.body_sd)
        gender_names = np.array(GENDERS)[codes]
        skin = sample_skin(
            self.skin_index,
            face_genders=gender_names,
            uniforms=uniforms(derive_seeds(p.seed, "skin", ids), SKIN_U),
            max_delta=self.max_delta,
            metric=p.metric,
            strings=False,  # taken from the index's string columns by row (string_sources)
        )
        out = {"codes": codes, "gender_names": gender_names, "seeds": seeds, "body": body, "face": face, "skin": skin}
        if not p.outfit_per_frame:
            out["outfit"] = self._outfits(derive_seeds(p.seed, "outfit", ids), gender_names)
        if p.scene_columns:
            from ..hair.sample import N_UNIFORMS as HAIR_U

            out["hair"] = self.hair.draw(gender_names, uniforms(derive_seeds(p.seed, "hair", ids), HAIR_U))
        return out

    def _outfits(self, seeds: np.ndarray, gender_names: np.ndarray) -> dict:
        from ..clothing.outfits import N_UNIFORMS as OUTFIT_U

        return self.outfits.sample_indices(
            seeds.size, None, gender_names.astype(object), uniforms=uniforms(seeds, OUTFIT_U)
        )

    def rows(self, start: int, stop: int):
        """Rows ``[start, stop)`` as a ``pyarrow.Table`` with :meth:`schema`."""
        from threadpoolctl import threadpool_limits

        # One BLAS thread: the products here are small (m x 48 by 48 x 48), and two BLAS threads
        # contending with the Parquet writer (and other jobs) on two cores made them ~3x slower.
        # GEMM splits rows and columns, not the sums, so the values are the same either way.
        with threadpool_limits(limits=1, user_api="blas"):
            return self._rows(start, stop)

    def _rows(self, start: int, stop: int):
        """:meth:`rows` under the BLAS limit. (:func:`.pipeline.chunk_tables` sets the limit
        once and calls :meth:`pose_columns` and :meth:`other_columns` itself, on threads.)"""
        import pyarrow as pa

        cols = {**self.other_columns(start, stop), **self.pose_columns(start, stop)}
        return pa.Table.from_pydict(cols, schema=self.schema())

    def _row_range(self, start: int, stop: int) -> np.ndarray:
        n = self.params.n
        if not (isinstance(start, int | np.integer) and isinstance(stop, int | np.integer) and 0 <= start <= stop <= n):
            raise BadArgument(f"rows must satisfy 0 <= start <= stop <= n ({n}), got [{start}, {stop})")
        return np.arange(start, stop, dtype=np.int64)

    def pose_columns(self, start: int, stop: int) -> dict:
        """The columns of rows ``[start, stop)`` that come from their pose draw (stream ``row``):
        ``pose_*`` and, with the scene columns, ``camera_look_at`` (the framed joint). Name ->
        Arrow array; with :meth:`other_columns`, every column of :meth:`schema`."""
        from ..poses import layout as L
        from ..poses.sample import N_UNIFORMS as POSE_U
        from .camera import N_UNIFORMS as CAM_U
        from .camera import look_at

        p = self.params
        r = self._row_range(start, stop)
        draw = self.pose.draw(uniforms(derive_seeds(p.seed, "row", r), POSE_U))
        cols = self.pose.columns(draw, r, prefix="pose_")
        del cols["pose_sample_id"]
        if p.scene_columns:
            u_side = uniforms(derive_seeds(p.seed, "camera", r), CAM_U)[:, 5]  # which hand a hands framing takes
            pose = draw["pose"]  # (n, 162) axis-angle in assetkit.poses.layout order
            cols["camera_look_at"] = fixed_float32(
                look_at(p.scene.camera, pose[:, L.ROOT], pose[:, L.BODY], draw["trans"], u_side)
            )
        return cols

    def other_columns(self, start: int, stop: int) -> dict:
        """Every column of rows ``[start, stop)`` but :meth:`pose_columns`': ids and seeds, the
        identity, skin, outfit, environment, camera and hair draws. Name -> Arrow array."""
        import pyarrow as pa

        from ..clothing.outfits import SLOTS
        from ..textures.transfer import ADJUST_SPACE

        p = self.params
        r = self._row_range(start, stop)
        ident = r // p.frames_per_identity
        # rows are in identity order, so the identities are a contiguous range
        uniq = np.arange(ident[0], ident[-1] + 1, dtype=np.int64) if r.size else ident
        inv = ident - (ident[0] if r.size else 0)
        block = self._identity_block(uniq)
        row_seeds = derive_seeds(p.seed, "row", r)
        # Arrays from numpy buffers, strings taken from prebuilt columns: pa.array would import
        # pandas and convert every row (arrow_arrays).
        cols = {
            "sample_id": from_numpy(r),
            "identity_id": from_numpy(ident),
            "frame_in_identity": from_numpy((r % p.frames_per_identity).astype(np.int32)),
            "gender": take(self._genders, from_numpy(block["codes"][inv])),
            "seed": from_numpy(seed_column(row_seeds)),
            "identity_seed": from_numpy(seed_column(block["seeds"][inv])),
            "body_betas": fixed_float32(block["body"][inv]),
            "face_identity": fixed_float32(block["face"][inv]),
            "body_fit": repeat_string(self.identity.body_fit_hash, r.size),
            "face_fit": repeat_string(self.identity.face_fit_hash, r.size),
        }
        skin = block["skin"]
        rows_of = {side: from_numpy(skin[f"{side}_row"][inv].astype(np.int32)) for side in ("face", "body")}
        for f in self._skin_schema:
            if f.name == "sample_id":
                continue
            if f.name in self._skin_strings:  # taken from the index's strings, not converted per row
                side, column = self._skin_strings[f.name]
                cols["skin_" + f.name] = take(column, rows_of[side])
            elif f.name == "adjust_space":
                cols["skin_" + f.name] = repeat_string(ADJUST_SPACE, r.size)
            elif pa.types.is_fixed_size_list(f.type):
                cols["skin_" + f.name] = fixed_float32(skin[f.name][inv])
            else:
                cols["skin_" + f.name] = from_numpy(skin[f.name][inv].astype(f.type.to_pandas_dtype()))
        if p.outfit_per_frame:
            idx = self._outfits(derive_seeds(p.seed, "outfit", r), block["gender_names"][inv])
            sel = np.arange(r.size)
        else:
            idx, sel = block["outfit"], inv
        picks = {s: _null_last(idx[s][sel], len(self._outfit_ids)) for s in SLOTS}  # one index array per slot
        for s in SLOTS:
            cols["outfit_" + s] = take(self._outfit_ids, picks[s])
        for name, (slot, files) in self._outfit_files.items():
            cols[name] = take(files, picks[slot])
        if p.scene_columns:
            cols.update(self._scene_columns(r, block["hair"], inv))
        return cols

    def _scene_columns(self, r: np.ndarray, hair: dict, inv: np.ndarray) -> dict:
        """Environment and camera per row (streams ``environment``, ``camera``; the camera's
        look-at point is a pose column), hair per identity."""
        from ..environments.sample import N_UNIFORMS as ENV_U
        from ..hair.paths import KINDS
        from .camera import N_UNIFORMS as CAM_U
        from .camera import draw_camera

        p, cam_cfg = self.params, self.params.scene.camera
        env = self.env.draw(uniforms(derive_seeds(p.seed, "environment", r), ENV_U))
        cam = draw_camera(cam_cfg, uniforms(derive_seeds(p.seed, "camera", r), CAM_U))
        f32 = np.float32
        env_pick = _null_last(env["index"], len(self._env_ids))
        cols = {
            "env_id": take(self._env_ids, env_pick),
            "env_map": take(self._scene_files["env_map"], env_pick),
            "env_rotation_deg": from_numpy(env["rotation"].astype(f32)),
            "env_exposure_ev": from_numpy(env["exposure"].astype(f32)),
            "ground_plane": from_numpy(env["ground"]),
            "camera_focal_mm": from_numpy(cam["focal"].astype(f32)),
            "camera_sensor_mm": from_numpy(np.full(r.size, cam_cfg.sensor_mm, f32)),
            "camera_distance_m": from_numpy(cam["distance"].astype(f32)),
            "camera_yaw_deg": from_numpy(cam["yaw"].astype(f32)),
            "camera_pitch_deg": from_numpy(cam["pitch"].astype(f32)),
            "camera_roll_deg": from_numpy(cam["roll"].astype(f32)),
            "image_width": from_numpy(np.full(r.size, cam_cfg.image_width, np.int32)),
            "image_height": from_numpy(np.full(r.size, cam_cfg.image_height, np.int32)),
        }
        for kind in KINDS:
            pick = _null_last(hair[kind][inv], len(self._hair_ids[kind]))
            cols[f"hair_{kind}"] = take(self._hair_ids[kind], pick)
            cols[f"hair_{kind}_payload"] = take(self._scene_files[f"hair_{kind}_payload"], pick)
        for key in ("melanin", "redness"):
            v = hair[key][inv]
            cols[f"hair_{key}"] = from_numpy(v.astype(f32), valid=~np.isnan(v))
            cols[f"hair_part_{key}"] = fixed_float32(hair[f"part_{key}"][inv])
        return cols

    def metadata(self) -> dict:
        return {
            "pose": self.pose.metadata(),
            "identity_fits": {"body_fit": self.identity.body_fit_hash, "face_fit": self.identity.face_fit_hash},
            "skin": {
                "metric": self.params.metric,
                "max_delta": self.max_delta,
                "textures_content_hash": self.skin_index.content_hash,
                "adjustment": "Lab' = scale * Lab + offset on the body albedo, CIELAB D65 from linear sRGB",
            },
            "outfit_probabilities": dict(self.outfits.config.probabilities),
            **({"scene": self._scene_metadata()} if self.params.scene_columns else {}),
        }

    def _scene_metadata(self) -> dict:
        from .camera import EXTENT_M, apertures

        h, v = apertures(self.params.scene.camera)
        return {
            "config": self.params.scene.to_dict(),
            "environments": list(self.env.ids),
            "hair_assets": {k: list(v) for k, v in self.hair.ids.items()},
            "environments_content": sorted(e.source_sha256 for e in self._env_entries.values()),
            "hair_content": sorted(e.source_sha256 for e in self._hair_entries.values()),
            "camera": {"apertures_mm": [h, v], "framed_extent_m": EXTENT_M[self.params.scene.camera.framing]},
            "conventions": "metres, degrees, Y up; env rotation about +Y; camera yaw/pitch about camera_look_at "
            "(docs/environments-hair.md)",
        }


def _outfit_file_tables(outfits) -> dict[str, tuple[str, np.ndarray]]:
    """``{column: (slot, paths)}``: per slot and render role of the slot's kind, the column
    ``outfit_<slot>_<role>`` and a string array (N+1,) of each asset's file for that role (null
    where it has none, and at index N: the empty slot), indexed like the sampler's asset ids."""
    from ..clothing.catalog import RENDER_ROLES, render_files
    from ..clothing.categories import category
    from ..clothing.outfits import SLOTS, slot_category

    files = [render_files(e) for e in outfits.entries]
    out = {}
    for slot in SLOTS:
        cat = category(slot_category(slot))
        if cat is None:
            continue
        for role in RENDER_ROLES[cat.kind]:
            paths = [
                f.get(role) if e.category == cat.name else None for e, f in zip(outfits.entries, files, strict=True)
            ]
            out[f"outfit_{slot}_{role}"] = (slot, _strings([*paths, None]))
    return out


def _scene_file_tables(envs: dict, hairs: dict, env, hair) -> dict:
    """File tables (see :func:`_null_last`) of the scene path columns: ``env_map`` (each map's
    stored file) and ``hair_<kind>_payload``, indexed like the samplers' ids; ``envs`` and
    ``hairs`` the catalogs' entries by id."""
    from ..hair.paths import KINDS

    out = {"env_map": _strings([*(envs[i].map_file for i in env.ids), None])}
    for kind in KINDS:
        out[f"hair_{kind}_payload"] = _strings([*(hairs[i].payload for i in hair.ids[kind]), None])
    return out


def _strings(values):
    """A ``pyarrow`` string array of ``values`` (str or None: null)."""
    return strings(list(values))


def _null_last(index: np.ndarray, size: int):
    """Take indices into a table of ``size`` entries whose last entry is null (ids and file
    tables): index -1 (none) -> the null. An int32 Arrow array, made once per slot and reused
    by every column taken with it."""
    index = np.asarray(index)
    return from_numpy(np.where(index < 0, size - 1, index).astype(np.int32))


def scene_fields() -> list:
    """The environment, camera and hair columns (units in docs/environments-hair.md)."""
    import pyarrow as pa

    from ..hair.paths import KINDS
    from ..tables import path_field

    f32 = pa.float32()
    names = ("env_rotation_deg", "env_exposure_ev")
    cam = (
        "camera_focal_mm",
        "camera_sensor_mm",
        "camera_distance_m",
        "camera_yaw_deg",
        "camera_pitch_deg",
        "camera_roll_deg",
    )
    return [
        pa.field("env_id", pa.string()),
        path_field("env_map"),  # the equirectangular HDR map
        *(pa.field(n, f32) for n in names),
        pa.field("ground_plane", pa.bool_()),
        *(pa.field(n, f32) for n in cam),
        pa.field("camera_look_at", pa.list_(f32, 3)),
        pa.field("image_width", pa.int32()),
        pa.field("image_height", pa.int32()),
        *(pa.field(f"hair_{k}", pa.string()) for k in KINDS),
        *(path_field(f"hair_{k}_payload") for k in KINDS),  # the strands (BasisCurves .usdc)
        pa.field("hair_melanin", f32),
        pa.field("hair_part_melanin", pa.list_(f32, 4)),
        pa.field("hair_redness", f32),
        pa.field("hair_part_redness", pa.list_(f32, 4)),
    ]
