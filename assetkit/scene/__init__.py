"""Recipe rows as complete USD scenes (``assetkit scene``); see :mod:`assetkit.scene.build` for the layout.

Python::

    from assetkit.scene import build_scenes
    results = build_scenes(library, "recipes/", (0, 10), "scenes/")

writes ``scenes/row_<row:09d>.usdc`` (+ ``row_<row>/body_albedo.png``, ``environments/``) and
returns one :class:`SceneResult` per row, with both USD validators' errors and warnings.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import AssetkitError, BadArgument, LibraryError
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from .body import BodyModel, load_body_model
from .build import SceneOptions, SceneResult, build_scene
from .rows import parse_rows, read_recipe_rows, settings_of

__all__ = ["SceneOptions", "SceneResult", "body_model_file", "build_scenes", "head_faces", "parse_rows"]

SCENE_SUFFIX = ".usdc"


def body_model_file(library: Library, given: str | Path | None = None) -> Path:
    """The neutral body model the recipes' betas belong to: ``given``, else the library's embedded one.

    The file must be the one the library's body fit used (same sha256), since ``body_betas`` are
    coefficients of that model's shape basis.
    """
    from ..identity.fits import EMBEDDED, MODEL_FILES
    from ..identity.store import load_body_fit

    path = Path(given) if given else library.root / EMBEDDED / MODEL_FILES["neutral"]
    if not path.is_file():
        raise BadArgument(
            "no body model: this library has no embedded synthetic model; pass --body-model "
            "(the neutral SMPL-H .npz the library's body fit used)",
            path=path,
        )
    try:
        fit = load_body_fit(library)
    except AssetkitError:
        return path  # no fit to compare with; the model is still usable
    expected = (fit.meta.get("inputs") or {}).get("neutral", {}).get("sha256")
    if expected:
        from ..hashing import sha256_bytes

        if sha256_bytes(path.read_bytes()) != expected:
            raise LibraryError(
                "is not the neutral model the library's body fit used (sha256 differs); the recipes' "
                "betas would shape a different body",
                path=path,
            )
    return path


def head_faces(model: BodyModel, head_joint: int = 15) -> np.ndarray | None:
    """(F,) bool: faces whose three vertices follow the head (the head joint and its descendants)
    with weight >= 0.5; they take the face texture. None when the model has no UVs or no head joint."""
    if model.uv is None or model.joints <= head_joint:
        return None
    head = np.zeros(model.joints, bool)
    head[head_joint] = True
    for j in range(head_joint + 1, model.joints):
        head[j] |= bool(head[model.parents[j]])
    w = model.weights[:, head].sum(axis=1)
    return (w[model.faces] >= 0.5).all(axis=1)


def build_scenes(
    library: Library,
    recipes: str | Path,
    rows: tuple[int, int | None],
    out_dir: str | Path,
    *,
    body_model: str | Path | None = None,
    options: SceneOptions | None = None,
    validate: bool = True,
    progress: ProgressSink = NULL_PROGRESS,
) -> list[SceneResult]:
    """Write one scene per recipe row in ``rows`` [start, stop) (stop None: every row from start) to
    ``out_dir``; see the module docstring.

    ``library`` gives the body model (and its fit); the files and catalogs the rows name are read
    from the recipes' asset root (``manifest.json["asset_root"]``): the library they were sampled
    from, or the bundle they were gathered into (``assetkit bundle``), so a bundle's scenes reference
    the bundle's files."""
    out = Path(out_dir)
    options = options or SceneOptions()
    start, stop = rows
    table, meta = read_recipe_rows(recipes, start, stop)
    model = load_body_model(body_model_file(library, body_model))
    heads = head_faces(model)
    names = tuple(
        (meta.get("sampler") or {}).get("pose", {}).get("expression_names") or meta.get("expression_names") or ()
    )
    columns = set(table.column_names)
    content_hash = library.content_hash()
    assets = _asset_library(recipes, library)
    from ..clothing.catalog import read_catalog

    clothing = read_catalog(assets)  # catalogs once for all rows
    env_catalog = hair_catalog = None
    if any(c.startswith("env_") for c in columns):
        from ..environments.catalog import read_catalog as read_environments

        env_catalog = read_environments(assets)
    if any(c.startswith("hair_") for c in columns):
        from ..hair.catalog import read_catalog as read_hair

        hair_catalog = read_hair(assets)
    results = []
    with progress.task("scenes", total=table.num_rows, unit="scene") as task:
        for i, record in enumerate(table.to_pylist()):
            row = start + i
            result = build_scene(
                assets, model, record, columns, settings_of(record, columns, row),
                out / f"row_{row:09d}{SCENE_SUFFIX}", row=row, head_faces=heads, expression_names=names,
                options=options, content_hash=content_hash, clothing=clothing, env_catalog=env_catalog,
                hair_catalog=hair_catalog,
            )  # fmt: skip
            if validate:
                _validate(result)
            results.append(result)
            task.advance(1)
    return results


def _asset_library(recipes: str | Path, library: Library) -> Library:
    """The library (or bundle, laid out like one) the recipes' path columns and asset ids resolve in."""
    path = Path(recipes)
    folder = path if path.is_dir() else path.parent
    if not (folder / "manifest.json").is_file():
        return library  # a lone Parquet table: the library it came from
    from ..recipes.shards import asset_root, read_manifest

    manifest = read_manifest(folder)
    if "asset_root" not in manifest:
        return library
    root = asset_root(folder, manifest)
    return library if root.resolve() == library.root.resolve() else Library(root)


def _validate(result: SceneResult) -> None:
    """Both USD validators' errors and warnings into ``result``."""
    from ..usd import validate_usd

    for f in validate_usd(result.path):
        text = f"{f.validator}:{f.rule}: {f.message}" + (f" at {f.at}" if f.at else "")
        if f.severity == "error":
            result.validation_errors.append(text)
        elif f.severity == "warning":
            result.validation_warnings.append(text)
