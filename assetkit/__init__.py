"""assetkit: catalogs, QA reports and sampling tables for synthetic-human asset libraries.

The public API (see ``docs/api.md``)::

    import assetkit
    lib = assetkit.open_library()            # None: the embedded default library
    poses = lib.sample_poses(n=1000, seed=0)  # a pyarrow.Table (no out= given)

:func:`open_library` returns an :class:`assetkit.api.Library` with domain accessors
(``lib.poses.catalog``, ``lib.textures.summary()``, ...), ``ingest``, ``qa`` and the samplers;
:class:`Recipes` regenerates any recipe row from a run's ``manifest.json``. The CLI
(``assetkit.cli``) is a thin layer over these calls. Importing assetkit is light: pxr,
scikit-learn, colour-science and OpenImageIO load only inside the calls that need them.
"""

from .api import DomainView, Library, Recipes, bundle, export_pose, open_library, verify  # noqa: E402
from .errors import AssetkitError, AssetkitWarning  # noqa: E402
from .version import __version__

__all__ = [
    "AssetkitError",
    "AssetkitWarning",
    "DomainView",
    "Library",
    "Recipes",
    "__version__",
    "bundle",
    "export_pose",
    "open_library",
    "verify",
]
