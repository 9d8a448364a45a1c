"""Where the identity domain keeps its fits (paths relative to the library root, POSIX).

Identity has no catalog layer: its content is these fits, which the library content hash
covers (see :meth:`assetkit.library.Library.content_hash`). A leaf module.
"""

from __future__ import annotations

NAME = "identity"
DATA = f"data/{NAME}"
BODY_FIT = f"{DATA}/body_transfer.npz"
FACE_FIT = f"{DATA}/face_gaussians.npz"
