"""``assetkit bundle`` and ``assetkit verify``: portable render bundles (docs/bundles.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import EXIT_REJECTED, JsonOpt, command, emit_json, err, progress_sink


@command("bundle")
def bundle_cmd(
    recipes_dir: Annotated[Path, typer.Argument(help="Recipe folder written by `assetkit sample` (manifest.json).")],
    out: Annotated[Path, typer.Option("--out", help="Bundle folder to create (new or empty).")],
    library: Annotated[
        str | None,
        typer.Option(
            "--library", "-L", help="Library the recipes were sampled from (default: the manifest's asset_root)."
        ),
    ] = None,
    copy: Annotated[bool, typer.Option("--copy", help="Always copy files (default: hard-link when possible).")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Gather recipes and exactly the library files they reference into a folder that opens anywhere.

    Example:

    \b
        assetkit sample --n 100 --out recipes
        assetkit bundle recipes --out bundle
    """
    from ..api import bundle

    with progress_sink() as sink:
        result = bundle(recipes_dir, out, library=library, copy=copy, progress=sink)
    if json_out:
        emit_json(result.to_dict())
        return
    typer.echo(
        f"bundled {result.rows:,} rows in {result.shards} shard(s) and {result.library_files} library file(s) "
        f"({result.library_bytes / 2**20:.1f} MiB, {result.linked} hard-linked) into {result.bundle}"
    )
    if result.usd_written:
        typer.echo(f"wrote the USD of {result.usd_written} shard(s) (the recipe folder had none)")


@command("verify")
def verify_cmd(
    bundle: Annotated[Path, typer.Argument(help="Bundle folder (bundle.json).")],
    json_out: JsonOpt = False,
) -> None:
    """Recheck every file of a bundle against its bundle.json; exit 1 naming any missing or modified file.

    Example:

    \b
        assetkit verify bundle
    """
    from ..api import verify

    with progress_sink() as sink:
        result = verify(bundle, sink)
    for rel in result.missing:
        err(f"missing: {bundle / rel}")
    for rel in result.modified:
        err(f"modified: {bundle / rel}")
    if json_out:
        emit_json(result.to_dict())
    else:
        state = "ok" if result.ok else f"{len(result.missing)} missing, {len(result.modified)} modified"
        extra = f"; {len(result.unlisted)} file(s) not in bundle.json" if result.unlisted else ""
        typer.echo(f"{bundle}: {result.checked} files checked, {state}{extra}")
    if not result.ok:
        raise typer.Exit(EXIT_REJECTED)
