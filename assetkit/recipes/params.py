"""Parameters of ``assetkit sample`` (every one recorded in the shards and the manifest)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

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

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gender_mix"] = [float(x) for x in self.gender_mix]
        d["pose"] = {k: v for k, v in asdict(self.pose).items() if k not in ("n", "seed")}
        d["scene"] = self.scene.to_dict()
        return d
