"""The scene options of ``assetkit sample``: environment, camera and hair distributions.

A scene config file (``--scene-config``, JSON or TOML) has up to three sections, every key
optional (defaults below); an unknown section or key, a wrong type or a value out of range is
a :class:`~assetkit.errors.BadArgument` naming it. Command-line options override the file.

``[environment]``
  ``indoor_share`` (null or 0..1): share of frames lit by indoor maps (null: every map equally
  likely; maps whose sidecar states no setting count as outdoor); ``rotation_deg`` ([lo, hi],
  default [0, 360]): ``env_rotation_deg`` is uniform in it, about +Y; ``exposure_jitter_ev``
  (>= 0, default 0.5): ``env_exposure_ev`` is the map's calibrated ``exposure_ev`` plus a uniform
  draw in ±this; ``ground_plane_prob`` (0..1, default 1): share of frames with the shadow-catching
  ground plane.

``[camera]``
  ``framing`` (body | face | hands, default body): what ``camera_look_at`` is — the pelvis, the
  head joint, or the middle of one hand (left or right, even odds); ``focal_mm`` ([lo, hi],
  default by framing: body [35, 85], face [50, 135], hands [50, 100]); ``sensor_mm`` (default
  36); ``fill`` ([lo, hi], default [0.6, 0.9]): the framed extent's share of the image's shorter
  side, which sets ``camera_distance_m``; ``yaw_deg`` ([lo, hi], default [-180, 180]);
  ``pitch_deg`` ([lo, hi], default [-10, 30]); ``roll_deg`` (>= 0, default 3: uniform in ±);
  ``image_width``/``image_height`` (pixels, default 256 x 256).

``[hair]``
  ``scalp_none`` (0..1, default 0.05): probability an identity has no scalp hair;
  ``beard_male``/``beard_female``/``beard_neutral`` (0..1, defaults 0.4 / 0 / 0); ``colour_sd``
  (>= 0, default 0.08): spread of the identity's colour around its scalp asset's authored
  colour; ``part_jitter`` (>= 0, default 0.03): each part's deviation from the identity colour.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..errors import BadArgument

FRAMINGS = ("body", "face", "hands")
FOCAL_BY_FRAMING = {"body": (35.0, 85.0), "face": (50.0, 135.0), "hands": (50.0, 100.0)}
MAX_IMAGE_SIDE = 16384


@dataclass(frozen=True)
class EnvironmentConfig:
    indoor_share: float | None = None
    rotation_deg: tuple[float, float] = (0.0, 360.0)
    exposure_jitter_ev: float = 0.5
    ground_plane_prob: float = 1.0


@dataclass(frozen=True)
class CameraConfig:
    framing: str = "body"
    focal_mm: tuple[float, float] | None = None
    sensor_mm: float = 36.0
    fill: tuple[float, float] = (0.6, 0.9)
    yaw_deg: tuple[float, float] = (-180.0, 180.0)
    pitch_deg: tuple[float, float] = (-10.0, 30.0)
    roll_deg: float = 3.0
    image_width: int = 256
    image_height: int = 256

    @property
    def focal_range(self) -> tuple[float, float]:
        return self.focal_mm if self.focal_mm is not None else FOCAL_BY_FRAMING[self.framing]


@dataclass(frozen=True)
class HairConfig:
    scalp_none: float = 0.05
    beard_male: float = 0.4
    beard_female: float = 0.0
    beard_neutral: float = 0.0
    colour_sd: float = 0.08
    part_jitter: float = 0.03


@dataclass(frozen=True)
class SceneConfig:
    environment: EnvironmentConfig = field(default_factory=EnvironmentConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    hair: HairConfig = field(default_factory=HairConfig)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["camera"]["focal_mm"] = list(self.camera.focal_range)
        for section in d.values():
            for k, v in section.items():
                if isinstance(v, tuple):
                    section[k] = list(v)
        return d

    @classmethod
    def from_dict(cls, data) -> SceneConfig:
        if not isinstance(data, dict):
            raise BadArgument("scene config must be an object with sections environment, camera, hair")
        unknown = sorted(set(data) - {"environment", "camera", "hair"})
        if unknown:
            raise BadArgument(f"scene config: unknown section(s) {unknown}; expected environment, camera, hair")
        return cls().with_overrides({s: dict(v) if isinstance(v, dict) else v for s, v in data.items()})

    def with_overrides(self, overrides: dict[str, dict]) -> SceneConfig:
        """A copy with ``{section: {key: value}}`` applied and checked (None values are skipped)."""
        out = {}
        for name in ("environment", "camera", "hair"):
            section = getattr(self, name)
            given = overrides.get(name, {})
            if not isinstance(given, dict):
                raise BadArgument(f"scene config: [{name}] must be a table of key = value")
            known = {f.name for f in fields(section)}
            bad = sorted(set(given) - known)
            if bad:
                raise BadArgument(f"scene config: unknown key(s) {bad} in [{name}]; known: {', '.join(sorted(known))}")
            values = {k: _coerce(name, k, v) for k, v in given.items() if v is not None or k == "indoor_share"}
            out[name] = replace(section, **values)
        cfg = SceneConfig(**out)
        cfg.validate()
        return cfg

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> SceneConfig:
        from ..safe_io import load_json_file, read_regular_bytes

        path = Path(path)
        try:
            if path.suffix.lower() == ".toml":
                import tomllib

                data = tomllib.loads(read_regular_bytes(path, 1 << 20, "scene config").decode("utf-8"))
            else:
                data = load_json_file(path, "scene config", BadArgument)
        except (ValueError, UnicodeDecodeError) as exc:
            raise BadArgument(f"scene config does not parse ({exc})", path=path) from None
        except OSError as exc:
            raise BadArgument(f"scene config cannot be read ({exc.strerror or exc})", path=path) from None
        try:
            return cls.from_dict(data)
        except BadArgument as exc:
            raise BadArgument(exc.message, path=path) from None

    def validate(self) -> None:
        e, c, h = self.environment, self.camera, self.hair
        if e.indoor_share is not None:
            _prob("environment", "indoor_share", e.indoor_share)
        _range("environment", "rotation_deg", e.rotation_deg, -720, 720)
        _nonneg("environment", "exposure_jitter_ev", e.exposure_jitter_ev, 10)
        _prob("environment", "ground_plane_prob", e.ground_plane_prob)
        if c.framing not in FRAMINGS:
            raise BadArgument(f"camera framing must be one of {', '.join(FRAMINGS)}, got {c.framing!r}")
        _range("camera", "focal_mm", c.focal_range, 1, 2000, positive=True)
        if not (_finite(c.sensor_mm) and 1 <= c.sensor_mm <= 100):
            raise BadArgument(f"camera sensor_mm must be in [1, 100], got {c.sensor_mm!r}")
        _range("camera", "fill", c.fill, 0.01, 1, positive=True)
        _range("camera", "yaw_deg", c.yaw_deg, -360, 360)
        _range("camera", "pitch_deg", c.pitch_deg, -89, 89)
        _nonneg("camera", "roll_deg", c.roll_deg, 180)
        for k in ("image_width", "image_height"):
            v = getattr(c, k)
            if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= MAX_IMAGE_SIDE):
                raise BadArgument(f"camera {k} must be an integer in [1, {MAX_IMAGE_SIDE}], got {v!r}")
        for k in ("scalp_none", "beard_male", "beard_female", "beard_neutral"):
            _prob("hair", k, getattr(h, k))
        _nonneg("hair", "colour_sd", h.colour_sd, 1)
        _nonneg("hair", "part_jitter", h.part_jitter, 1)


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _prob(section: str, key: str, v) -> None:
    if not (_finite(v) and 0 <= v <= 1):
        raise BadArgument(f"{section} {key} must be a number in [0, 1], got {v!r}")


def _nonneg(section: str, key: str, v, hi: float) -> None:
    if not (_finite(v) and 0 <= v <= hi):
        raise BadArgument(f"{section} {key} must be a number in [0, {hi:g}], got {v!r}")


def _range(section: str, key: str, v, lo: float, hi: float, positive: bool = False) -> None:
    ok = isinstance(v, tuple) and len(v) == 2 and all(_finite(x) and lo <= x <= hi for x in v) and v[0] <= v[1]
    if not ok:
        raise BadArgument(f"{section} {key} must be [lo, hi] with {lo:g} <= lo <= hi <= {hi:g}, got {v!r}")


def _coerce(section: str, key: str, v):
    """JSON/TOML values to the dataclass types: ranges to float tuples, ints kept, numbers as float."""
    if isinstance(v, list):
        if len(v) != 2 or not all(_finite(x) for x in v):
            raise BadArgument(f"{section} {key} must be [lo, hi] (two numbers), got {json.dumps(v)[:60]}")
        return (float(v[0]), float(v[1]))
    if isinstance(v, tuple):
        return tuple(float(x) for x in v)
    if key in ("image_width", "image_height", "framing"):
        return v
    if _finite(v):
        return float(v)
    if v is None:
        return None
    raise BadArgument(f"{section} {key} has the wrong type ({type(v).__name__})")
