"""Which pose classes are T-poses: each component's mean pose against the rest pose.

SMPL's zero pose is the T-pose (the rest pose). A mixture component is T-pose-like when the
geodesic angle between its mean rotation and the identity is within a threshold at *every*
body joint 1..21: the worst joint decides, since standing with the arms down is only ~0.1 rad
from the T-pose averaged over 21 joints but 1.1 rad at each shoulder. Imports only numpy, so
the CLI can show the defaults without loading the fitting code.
"""

from __future__ import annotations

import numpy as np

from ..errors import BadArgument

N_BODY = 21
# Worst-joint distance (radians) of a component mean from the rest pose up to which the
# component is a T-pose. Between the two cases it separates (README "classify-poses"): on the
# test libraries (tests/tpose_fixtures.py: holds varying by subject with sigma up to 0.15 rad
# per axis-angle component) T-pose component means reach ~0.7 rad at their worst joint, while
# a library with no T-pose (half of it standing with the arms down, 1.1 rad at the shoulders)
# has no class mean nearer than 0.99 rad.
DEFAULT_TPOSE_THRESHOLD = 0.75


def joint_cosines(body: np.ndarray) -> np.ndarray:
    """(n, 63) body axis-angle -> (n, 21) cosine of each joint's rotation angle (``(tr R - 1) / 2``)."""
    v = np.asarray(body, dtype=np.float64).reshape(-1, N_BODY, 3)
    return np.cos(np.linalg.norm(v, axis=-1))


def component_rest_distances(cosines: np.ndarray, resp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each component's mean pose measured against the rest pose, joint by joint.

    ``cosines`` (n, 21) from :func:`joint_cosines`, ``resp`` (n, K) responsibilities. For
    joint ``j`` of component ``k`` the mean rotation matrix ``M = E_k[R_j]`` (responsibility
    weighted, not re-projected onto the rotations) is compared with the identity by the
    geodesic formula, ``arccos((tr M - 1) / 2) = arccos(E_k[cos theta_j])``. For a tight
    component this is the geodesic angle of its mean; for a spread one it grows with the
    spread, so a broad component of motion whose average happens to sit near the rest pose
    (joints swinging either side of zero) is not taken for a T-pose. Returns ``(worst (K,),
    per_joint (K, 21))`` in radians, in [0, pi]; a component with no weight is ``inf``.
    """
    c = np.asarray(cosines, dtype=np.float64)
    r = np.asarray(resp, dtype=np.float64)
    mass = r.sum(axis=0)
    mean_cos = (r.T @ c) / np.where(mass > 0, mass, 1.0)[:, None]  # (K, 21)
    per_joint = np.arccos(np.clip(mean_cos, -1.0, 1.0))
    per_joint[mass <= 0] = np.inf
    return per_joint.max(axis=1), per_joint


def check_tpose_threshold(value: float) -> None:
    """``--tpose-threshold`` is an angle in (0, pi] radians."""
    if not (isinstance(value, int | float | np.floating) and np.isfinite(value) and 0 < value <= np.pi):
        raise BadArgument(f"--tpose-threshold must be an angle in (0, pi] radians, got {value}")


def describe_tpose(meta: dict) -> str:
    """One line saying which classes are T-poses and how far their means are from rest."""
    parts = meta["tpose_components"]
    thr = meta["tpose_threshold"]
    if not parts:
        nearest = min((d for d in meta["rest_distance"].values() if d is not None), default=float("inf"))
        return (
            f"no T-pose-like component (nearest class mean {nearest:.2f} rad from the rest pose at its "
            f"worst joint; threshold {thr:g} rad): no frame is down-weighted as a T-pose"
        )
    dist = ", ".join(
        f"{c['class']}{' (part)' if c['part_of_split_class'] else ''} {c['rest_distance']:.2f} rad" for c in parts
    )
    return f"T-pose components: class {dist} (mean's worst joint within {thr:g} rad of the rest pose)"
