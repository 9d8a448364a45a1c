"""``assetkit export-pose``: one sampled row as a ``.smpl`` file or a UsdSkel animation."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from .app import EXIT_REJECTED, JsonOpt, command, emit_json, err


@command("export-pose")
def export_pose_cmd(
    table: Annotated[
        Path,
        typer.Argument(
            help="Pose table (sample-poses), recipe table (sample), or a recipe output folder with manifest.json.",
            show_default=False,
            metavar="TABLE",
        ),
    ],
    row: Annotated[
        int, typer.Option("--row", help="Row to export (0-based; global across shards).", show_default=False)
    ],
    fmt: Annotated[
        Literal["smpl", "usd"],
        typer.Option(
            "--format",
            help="smpl (Meshcapade .smpl, SMPL-H) or usd (UsdSkel animation).",
            case_sensitive=False,
            show_default=False,
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            help="Output file. Default: <table>_row<I>.smpl / .usda here; usd also writes .usdc / .usd by suffix.",
            show_default=False,
        ),
    ] = None,
    eyes: Annotated[bool, typer.Option("--eyes", help="usd: add the two eye joints to the skeleton.")] = False,
    validate: Annotated[
        bool, typer.Option("--validate", help="usd: run the USD validators on the result; exit 1 on errors.")
    ] = False,
    json_out: JsonOpt = False,
) -> None:
    """Write one sampled row as a .smpl file or a UsdSkel animation, to view it in existing tools.

    Example:

    
        assetkit export-pose poses.parquet --row 0 --format usd --out row0.usda
    """
    from ..interchange import export_pose

    result = export_pose(table, row, fmt.lower(), out, eyes=eyes)
    errors = []
    if validate and result.format == "usd":
        from ..usd import validate_usd

        errors = [f for f in validate_usd(result.path) if f.severity == "error"]
        for f in errors:
            err(f"error: {result.path}: {f.validator}:{f.rule}: {f.message}" + (f" at {f.at}" if f.at else ""))
    if json_out:
        emit_json({**result.to_dict(), "validation_errors": len(errors)})
    else:
        typer.echo(
            f"wrote row {result.row} of {result.source} ({result.kind}, {result.gender}) to {result.path} "
            f"[{result.format}, {result.joints} joints]"
        )
    if errors:
        raise typer.Exit(EXIT_REJECTED)
