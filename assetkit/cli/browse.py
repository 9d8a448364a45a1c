"""``assetkit browse --out site/``: write the static catalog browser."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import JsonOpt, LibraryOpt, command, emit_json, err, open_lib, progress_sink


@command("browse")
def browse_cmd(
    out: Annotated[
        Path, typer.Option(help="Output folder (index.html plus assets/); a previous site is replaced.")
    ] = Path("site"),
    fit: Annotated[bool, typer.Option("--fit/--no-fit", help="Fit pose classes when absent (as qa does).")] = True,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Write a static catalog browser (open index.html from disk; no server, no network):
    textures by ITA° with Monk buckets and filters, garments by category, pose classes and
    sequences with stick-figure previews, a page per asset with its attributes and files.

    Example:

    \b
        assetkit browse --out site
    """
    from ..browse.site import build_site

    lib = open_lib(library)
    with progress_sink() as sink:
        result = build_site(lib.folder, out, fit_classes=fit, progress=sink)
    if json_out:
        emit_json(result.to_dict())
        return
    for note in result.notes:
        err(f"note: {note}")
    counts = ", ".join(f"{k} {v}" for k, v in result.sections.items()) or "no assets"
    typer.echo(f"wrote {result.path / 'index.html'}: {counts}; {result.pages} pages, {result.images} images")
