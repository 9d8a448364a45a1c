"""``assetkit`` command line. Each module registers its commands on :data:`app.app`."""

from __future__ import annotations

from . import browse as _browse  # noqa: F401
from . import bundle as _bundle  # noqa: F401
from . import clothing as _clothing  # noqa: F401
from . import export as _export  # noqa: F401
from . import identity as _identity  # noqa: F401
from . import info as _info  # noqa: F401
from . import ingest as _ingest  # noqa: F401  (registers commands)
from . import poses as _poses  # noqa: F401
from . import preview as _preview  # noqa: F401
from . import qa as _qa  # noqa: F401
from . import recipes as _recipes  # noqa: F401
from . import render as _render  # noqa: F401
from . import textures as _textures  # noqa: F401
from .app import app


def main() -> None:
    """Console-script entry point."""
    app()
