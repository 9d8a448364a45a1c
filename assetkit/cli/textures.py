"""``assetkit match-skin``, ``assetkit bake-skin`` and ``assetkit sample-textures``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from .app import EXIT_REJECTED, FormatOpt, JsonOpt, LibraryOpt, Metric, command, emit_json, err, open_lib

MaxDeltaOpt = Annotated[
    float | None,
    typer.Option(
        "--max-delta", help="Largest colour difference accepted (default: redmean 20, ciede2000 3).", show_default=False
    ),
]
MetricOpt = Annotated[
    Metric,
    typer.Option("--metric", help="Skin-tone difference: redmean (ΔC on 8-bit sRGB) or ciede2000 (ΔE00 on CIELAB)."),
]


@command("match-skin")
def match_skin_cmd(
    face_id: Annotated[str, typer.Argument(help="Face texture id, e.g. face/f01 (the face/ prefix may be left out).")],
    library: LibraryOpt = None,
    max_delta: MaxDeltaOpt = None,
    metric: MetricOpt = "redmean",
    json_out: JsonOpt = False,
) -> None:
    """List body textures within --max-delta of a face texture's skin tone, nearest first.

    Exits 1 when no body texture is within the bound (the nearest one is named).

    Example:

    
        assetkit match-skin face/f01_0 --max-delta 20
    """
    result = open_lib(library).match_skin(face_id, max_delta=max_delta, metric=metric)
    if json_out:
        emit_json(result.to_dict())
    else:
        typer.echo(
            f"{result.face_texture} ({result.face_gender}, Monk {result.face_monk}): "
            f"{len(result.matches)} body texture(s) within {result.metric} {result.max_delta:g}"
        )
        for m in result.matches:
            flag = "" if m.gender_compatible else "  (gender differs)"
            typer.echo(f"  {m.body_texture:<32} {m.delta:8.2f}  {m.gender:<8} Monk {m.monk}{flag}")
    if not result.matches:
        if result.nearest is not None:
            err(
                f"no body texture within {result.max_delta:g}; nearest is {result.nearest.body_texture} "
                f"at {result.nearest.delta:.2f}"
            )
        raise typer.Exit(EXIT_REJECTED)


@command("bake-skin")
def bake_skin_cmd(
    face_id: Annotated[str, typer.Argument(help="Face texture id (face/<name>).")],
    body_id: Annotated[str, typer.Argument(help="Body texture id (body/<name>).")],
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Output image (.png .tif .exr .jpg); bit depth and colour space follow the body albedo."
        ),
    ],
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Write the body albedo adjusted (CIELAB mean/std transfer) to the face's skin tone.

    Exits 1 if the baked tone misses the target (mean within 1 ΔE2000, std within 5%).

    Example:

    
        assetkit bake-skin face/f01_0 body/b01_0 --out baked_albedo.png
    """
    result = open_lib(library).bake_skin(face_id, body_id, out)
    if json_out:
        emit_json(result.to_dict())
    else:
        typer.echo(
            f"wrote {result.out} ({result.width}x{result.height} {result.pixel_format} "
            f"{result.colour_space}); ΔE2000 to the face {result.delta_e2000_before:.2f} -> "
            f"{result.delta_e2000_after:.2f}, std error " + "/".join(f"{v:.1%}" for v in result.std_rel_error_after)
        )
    if not result.meets_target:
        err(
            "warning: the baked tone misses the target (1.0 ΔE2000, each std within 5%); for this pair the "
            "adjusted colours clip at the encodable range or round too coarsely at this bit depth. The "
            "shader parameters in sampling rows are unaffected."
        )
        raise typer.Exit(EXIT_REJECTED)


@command("sample-textures")
def sample_textures_cmd(
    library: LibraryOpt = None,
    n: Annotated[int, typer.Option("--n", help="Rows to sample.")] = 100_000,
    seed: Annotated[int, typer.Option(help="Seed: same library, options and seed give the same bytes.")] = 0,
    max_delta: MaxDeltaOpt = None,
    metric: MetricOpt = "redmean",
    stratify: Annotated[
        Literal["none", "monk"],
        typer.Option(help="Face draw: none, or monk (a Monk bucket uniformly, then a face in it)."),
    ] = "none",
    out: Annotated[Path, typer.Option(help="Output table.")] = Path("texture_samples.parquet"),
    fmt: FormatOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Write the texture sampling table: face, matched body, ΔC, adjustment and file paths per row.

    Example:

    
        assetkit sample-textures --n 1000 --stratify monk --out skins.parquet
    """
    result = open_lib(library).sample_textures(
        n, seed, out=out, fmt=fmt, max_delta=max_delta, metric=metric, stratify=stratify
    )
    if json_out:
        emit_json(result)
        return
    typer.echo(
        f"wrote {result['rows']:,} rows to {result['path']}; {result['within_bound']:,} within "
        f"{metric} {result['parameters']['max_delta']:g}, {result['gender_match']:,} gender-coherent"
    )
