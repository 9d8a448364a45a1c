"""Parameters of ``assetkit sample`` (every one recorded in the shards and the manifest)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..errors import BadArgument
from ..poses.sample import PoseSampleParams, check_rows_and_seed
from .scene import SceneConfig

MAX_SHARDS = 100_000


@dataclass
class RecipeParams:
    """``n`` rows; identities of ``frames_per_identity`` rows each (the last may be shorter);
    ``gender_mix`` male, female, neutral weights; skin matching bound ``max_delta`` (None: the
    metric's default) in ``metric``; outfit probabilities (None: defaults) and whether each
    frame of an identity gets its own outfit; ``body_sd`` scales the body-shape draws;
    ``pose`` holds the pose sampler's options (its ``n``/``seed`` are ignored); ``scene`` the
    environment, camera and hair distributions (:mod:`.scene`), whose columns ``scene_columns``
    switches on (off only to measure or to reproduce tables of the four-stage schema)."""

    n: int = 100_000
    seed: int = 0
    shards: int = 1
    frames_per_identity: int = 1
    gender_mix: tuple[float, float, float] = (1.0, 1.0, 1.0)
    max_delta: float | None = None
    metric: str = "redmean"
    outfit_probabilities: dict | None = None
    outfit_per_frame: bool = False
    body_sd: float = 1.0
    pose: PoseSampleParams = field(default_factory=PoseSampleParams)
    scene: SceneConfig = field(default_factory=SceneConfig)
    scene_columns: bool = True

    @property
    def identities(self) -> int:
        return -(-self.n // self.frames_per_identity)

    def validate(self) -> None:
        check_rows_and_seed(self.n, self.seed)
        if not isinstance(self.frames_per_identity, int | np.integer) or self.frames_per_identity < 1:
            raise BadArgument(f"--frames-per-identity must be a positive integer, got {self.frames_per_identity}")
        if not isinstance(self.shards, int | np.integer) or not 1 <= self.shards <= MAX_SHARDS:
            raise BadArgument(f"--shards must be an integer in [1, {MAX_SHARDS}], got {self.shards}")
        if self.shards > self.identities:
            raise BadArgument(
                f"--shards {self.shards} is more than the {self.identities} identities; an identity's "
                "frames stay in one shard, so use at most that many shards"
            )
        if not (np.isfinite(self.body_sd) and self.body_sd >= 0):
            raise BadArgument(f"--body-sd must be a finite number >= 0, got {self.body_sd}")
        pose = PoseSampleParams(**{**asdict(self.pose), "n": 1, "seed": 0})
        pose.validate()
        self.scene.validate()

    @classmethod
    def from_dict(cls, d: dict) -> RecipeParams:
        """The parameters :meth:`to_dict` recorded (a manifest's or a shard's ``parameters``).
        Raises :class:`BadArgument` naming any key this assetkit does not know."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise BadArgument(f"unknown recipe parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        pose_d = dict(d.get("pose") or {})
        pose_known = {f.name for f in fields(PoseSampleParams)} - {"n", "seed"}
        pose_unknown = sorted(set(pose_d) - pose_known)
        if pose_unknown:
            raise BadArgument(f"unknown pose parameter(s) {', '.join(pose_unknown)}")
        kw = {k: v for k, v in d.items() if k != "pose"}
        if "gender_mix" in kw:
            kw["gender_mix"] = tuple(float(x) for x in kw["gender_mix"])
        if "scene" in kw:
            # The recorded scene holds resolved values (the framing's focal range): same rows.
            kw["scene"] = SceneConfig.from_dict(kw["scene"])
        return cls(**kw, pose=PoseSampleParams(**pose_d))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gender_mix"] = [float(x) for x in self.gender_mix]
        d["pose"] = {k: v for k, v in asdict(self.pose).items() if k not in ("n", "seed")}
        d["scene"] = self.scene.to_dict()
        return d
