"""``assetkit scene`` (recipe rows -> USD scenes) and ``assetkit render`` (scenes -> images, Blender's Cycles)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import EXIT_REJECTED, JsonOpt, LibraryOpt, command, emit_json, err, progress_sink

RowsOpt = Annotated[
    str | None,
    typer.Option("--rows", help="Rows START:STOP (global across shards), START:, or ROW. Default: every row."),
]
BodyModelOpt = Annotated[
    Path | None,
    typer.Option(help="Neutral body model .npz the library's body fit used (default: the embedded one)."),
]


def _scenes(library, recipes: Path, rows: str | None, out: Path, body_model: Path | None) -> list:
    from ..default_library import resolve_library
    from ..scene import build_scenes, parse_rows

    lib = resolve_library(library)
    with progress_sink() as sink:
        return build_scenes(lib, recipes, parse_rows(rows), out, body_model=body_model, progress=sink)


def _report_scenes(results) -> int:
    bad = 0
    for r in results:
        for e in r.validation_errors:
            err(f"error: {r.path}: {e}")
        for w in r.validation_warnings:
            err(f"warning: {r.path}: {w}")
        bad += bool(r.validation_errors)
    if results and results[0].defaulted:
        err(f"note: the recipes have no {', '.join(results[0].defaulted)} column(s); defaults used (docs/rendering.md)")
    return bad


@command("scene")
def scene_cmd(
    recipes: Annotated[Path, typer.Argument(help="Recipe folder (manifest.json) or recipe Parquet file.")] = Path(
        "recipes"
    ),
    out: Annotated[Path, typer.Option(help="Output folder for row_<N>.usdc scenes.")] = Path("scenes"),
    rows: RowsOpt = None,
    body_model: BodyModelOpt = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Write each recipe row as a complete USD scene (UsdSkel body, skin, garments, environment, camera).

    Example:

    \b
        assetkit scene recipes --rows 0:10 --out scenes
    """
    results = _scenes(library, recipes, rows, out, body_model)
    bad = _report_scenes(results)
    if json_out:
        emit_json([r.to_dict() for r in results])
    else:
        typer.echo(
            f"wrote {len(results)} scene(s) to {out} ({len(results) - bad} validate clean under both validators)"
        )
    if bad:
        raise typer.Exit(EXIT_REJECTED)


@command("render")
def render_cmd(
    inputs: Annotated[
        list[Path] | None,
        typer.Argument(help="Scene files (.usd/.usda/.usdc) or recipe folders/files. Default: ./recipes."),
    ] = None,
    out: Annotated[Path, typer.Option(help="Output folder for the images.")] = Path("renders"),
    samples: Annotated[int, typer.Option(help="Cycles samples per pixel.")] = 16,
    device: Annotated[str, typer.Option(help="Cycles device (CPU).")] = "CPU",
    passes: Annotated[str, typer.Option(help="Extra passes written to an EXR: depth,segmentation.")] = "",
    rows: RowsOpt = None,
    threads: Annotated[int | None, typer.Option(help="Render threads (default: all cores).")] = None,
    body_model: BodyModelOpt = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Render scenes (recipe rows are made into scenes under OUT/scenes first) with Cycles: one PNG per row.

    Example:

    \b
        assetkit render recipes --rows 0:10 --out renders --samples 16 --passes depth,segmentation
    """
    from ..render import SCENE_SUFFIXES, render_scenes

    inputs = inputs or [Path("recipes")]  # where `assetkit sample` writes by default
    scenes = [p for p in inputs if p.suffix.lower() in SCENE_SUFFIXES]
    bad_scenes = 0
    for source in (p for p in inputs if p.suffix.lower() not in SCENE_SUFFIXES):
        made = _scenes(library, source, rows, out / "scenes", body_model)
        bad_scenes += _report_scenes(made)
        scenes += [Path(r.path) for r in made]
    wanted = tuple(p.strip() for p in passes.split(",") if p.strip())
    with progress_sink() as sink:
        results = render_scenes(
            scenes, out, samples=samples, device=device, passes=wanted, threads=threads, progress=sink
        )
    failed = [r for r in results if r.error]
    for r in failed:
        err(f"rejected: {r.scene}: {r.error}")
    if json_out:
        emit_json([r.to_dict() for r in results])
    else:
        done = [r for r in results if not r.error]
        mean = sum(r.seconds for r in done) / len(done) if done else 0.0
        typer.echo(
            f"rendered {len(done)} of {len(results)} image(s) to {out} ({mean:.1f} s per image, {samples} samples)"
        )
    if failed or bad_scenes:
        raise typer.Exit(EXIT_REJECTED)
