"""Recipe rows for scenes: reading a row range, and the per-row scene settings with their fallbacks.

A recipe source is a recipe Parquet file or a recipe folder (``manifest.json`` + shards, rows
global across shards in manifest order). ``--rows a:b`` selects rows ``[a, b)``; ``a`` alone is
one row.

Scene settings come from the row's columns where the table has them (environment, ground,
camera, image size: the columns of issue 13). A table without a column gets the documented
default of :data:`DEFAULTS`, and every scene records which settings were defaulted
(``customLayerData.assetkit.defaulted``), so a fallback is never silent; a column the table has
is always used, and a null cell in it is an error naming the row and column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import BadArgument, UnreadableFile

# Defaults for tables without the environment/camera columns (docs/rendering.md, "Fallbacks").
DEFAULTS: dict[str, Any] = {
    "env_id": "",  # "" = the built-in daylight sky (:mod:`assetkit.scene.environment`)
    "env_rotation_deg": 0.0,
    "env_exposure_ev": 0.0,
    "ground_plane": True,
    "camera_focal_mm": 50.0,
    "camera_sensor_mm": 36.0,
    "camera_distance_m": None,  # None: frame the posed body (bounding sphere, 10 % margin)
    "camera_yaw_deg": 0.0,
    "camera_pitch_deg": 5.0,
    "camera_roll_deg": 0.0,
    "camera_look_at": None,  # None: the posed body's bounding-box centre
    "image_width": 256,
    "image_height": 256,
}
HAIR_COLUMNS = ("hair_scalp", "hair_eyebrows", "hair_eyelashes", "hair_beard")


@dataclass(frozen=True)
class SceneSettings:
    """The row's environment, ground, camera and image size (units in the names)."""

    env_id: str
    env_rotation_deg: float
    env_exposure_ev: float
    ground_plane: bool
    camera_focal_mm: float
    camera_sensor_mm: float
    camera_distance_m: float | None
    camera_yaw_deg: float
    camera_pitch_deg: float
    camera_roll_deg: float
    camera_look_at: tuple[float, float, float] | None
    image_width: int
    image_height: int
    defaulted: tuple[str, ...] = field(default=())


def parse_rows(text: str | None) -> tuple[int, int | None]:
    """``"a:b"`` -> (a, b); ``"a"`` -> (a, a + 1); ``":b"`` -> (0, b); ``"a:"`` / ``None`` / ``""`` -> to
    the end (``stop`` None). Raises :class:`BadArgument`."""
    if text is None or not text.strip():
        return 0, None
    if text.strip().endswith(":") and text.count(":") == 1:
        head = text.strip()[:-1]
        try:
            start = int(head) if head else 0
        except ValueError:
            raise BadArgument(f"--rows takes START:STOP or ROW (integers), got {text!r}") from None
        if start < 0:
            raise BadArgument(f"--rows {text!r}: need 0 <= START")
        return start, None
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            start, stop = int(a) if a.strip() else 0, int(b)
        else:
            start = int(text)
            stop = start + 1
    except ValueError:
        raise BadArgument(f"--rows takes START:STOP or ROW (integers), got {text!r}") from None
    if not 0 <= start < stop:
        raise BadArgument(f"--rows {text!r}: need 0 <= START < STOP")
    return start, stop


def recipe_files(source: str | Path) -> list[Path]:
    """The Parquet shards of a recipe file or folder, in row order."""
    path = Path(source)
    if path.is_dir() or path.name == "manifest.json":
        from ..recipes.shards import read_manifest

        folder = path if path.is_dir() else path.parent
        shards = read_manifest(folder).get("shards") or []
        return [folder / s["file"] for s in sorted(shards, key=lambda s: s["rows"][0])]
    if not path.is_file():
        raise UnreadableFile("recipe table does not exist", path=path)
    return [path]


def read_recipe_rows(source: str | Path, start: int, stop: int | None):
    """Rows ``[start, stop)`` (clipped to the table; ``stop`` None: to the end) as a ``pyarrow.Table``
    and the table's metadata dict."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..interchange.read_row import _parquet_meta

    parts: list = []
    meta: dict = {}
    offset = 0
    for f in recipe_files(source):
        try:
            pf = pq.ParquetFile(str(f))
        except Exception as exc:
            raise UnreadableFile(f"not a readable Parquet table ({exc})", path=f) from None
        if "sample_id" not in pf.schema_arrow.names or "body_betas" not in pf.schema_arrow.names:
            raise UnreadableFile(
                "not a recipe table (no sample_id / body_betas columns: use 'assetkit sample')", path=f
            )
        meta = meta or _parquet_meta(pf)
        n = pf.metadata.num_rows
        lo, hi = max(start - offset, 0), n if stop is None else min(stop - offset, n)
        if lo < hi:
            parts.append(pf.read().slice(lo, hi - lo))
        offset += n
    if not parts:
        raise BadArgument(f"rows {start}:{stop} are out of range: the recipes hold {offset} rows", path=source)
    return pa.concat_tables(parts), meta


def settings_of(record: dict, columns: set[str], row: int) -> SceneSettings:
    """The :class:`SceneSettings` of one row (``record``: column -> value) given the table's columns."""
    values: dict[str, Any] = {}
    defaulted: list[str] = []
    for name, default in DEFAULTS.items():
        if name not in columns:
            values[name] = default
            defaulted.append(name)
            continue
        v = record[name]
        if v is None and name == "env_id":  # null: the library has no environments (issue 13)
            values[name] = DEFAULTS[name]
            defaulted.append("env_id (null)")
            continue
        if v is None:
            raise BadArgument(f"row {row}: column {name!r} is null; a scene needs a value")
        values[name] = v
    look = values["camera_look_at"]
    if look is not None:
        look = tuple(float(x) for x in look)
        if len(look) != 3 or not all(math.isfinite(x) for x in look):
            raise BadArgument(f"row {row}: camera_look_at must be 3 finite numbers (metres), got {look}")
    for name in ("camera_focal_mm", "camera_sensor_mm"):
        if not float(values[name]) > 0:
            raise BadArgument(f"row {row}: {name} must be > 0, got {values[name]}")
    if values["camera_distance_m"] is not None and not float(values["camera_distance_m"]) > 0:
        raise BadArgument(f"row {row}: camera_distance_m must be > 0, got {values['camera_distance_m']}")
    w, h = int(values["image_width"]), int(values["image_height"])
    if not (0 < w <= 16384 and 0 < h <= 16384):
        raise BadArgument(f"row {row}: image size {w}x{h} must be 1..16384 pixels each way")
    return SceneSettings(
        env_id=str(values["env_id"] or ""),
        env_rotation_deg=float(values["env_rotation_deg"]),
        env_exposure_ev=float(values["env_exposure_ev"]),
        ground_plane=bool(values["ground_plane"]),
        camera_focal_mm=float(values["camera_focal_mm"]),
        camera_sensor_mm=float(values["camera_sensor_mm"]),
        camera_distance_m=None if values["camera_distance_m"] is None else float(values["camera_distance_m"]),
        camera_yaw_deg=float(values["camera_yaw_deg"]),
        camera_pitch_deg=float(values["camera_pitch_deg"]),
        camera_roll_deg=float(values["camera_roll_deg"]),
        camera_look_at=look,
        image_width=w,
        image_height=h,
        defaulted=tuple(defaulted),
    )


def apertures(s: SceneSettings) -> tuple[float, float]:
    """(horizontal, vertical) aperture, mm: ``camera_sensor_mm`` spans the image's longer side (as the
    recipe columns define it, Blender's sensor fit AUTO)."""
    long_side = max(s.image_width, s.image_height)
    return s.camera_sensor_mm * s.image_width / long_side, s.camera_sensor_mm * s.image_height / long_side


def camera_placement(s: SceneSettings, bbox: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eye, target) in metres: the camera ``distance`` from ``look_at`` in direction (yaw about +Y
    from +Z, the body's front; pitch up from the horizontal), as the recipe columns define it.
    ``bbox`` (2,3) frames the posed body where the table has no look-at or distance."""
    from ..recipes.camera import camera_position

    target = np.asarray(s.camera_look_at, dtype=np.float64) if s.camera_look_at else bbox.mean(axis=0)
    if s.camera_distance_m is not None:
        distance = s.camera_distance_m
    else:
        radius = 0.5 * float(np.linalg.norm(bbox[1] - bbox[0]))
        half_fov = math.atan(0.5 * min(apertures(s)) / s.camera_focal_mm)
        distance = 1.1 * radius / math.sin(half_fov)
    eye = camera_position(
        target[None], np.array([distance]), np.array([s.camera_yaw_deg]), np.array([s.camera_pitch_deg])
    )
    return eye[0], target
