"""``assetkit preview poses TABLE`` (contact sheet PNG) and ``assetkit preview sequence ID`` (GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import TYPER_SETTINGS, JsonOpt, LibraryOpt, app, emit_json, err, handle_errors, help_when_bare

preview_app = typer.Typer(
    name="preview",
    help="Look at poses: stick-figure contact sheets of table rows, animated sequences.",
    add_completion=False,
    **TYPER_SETTINGS,
)
app.add_typer(preview_app, name="preview")


@preview_app.callback()
def _preview(ctx: typer.Context) -> None:
    """Look at poses: stick-figure contact sheets of table rows, animated sequences."""
    help_when_bare(ctx)


BodyModelOpt = Annotated[
    Path | None,
    typer.Option(
        "--body-model",
        help="SMPL-H model .npz (with J_regressor) for the rest joints. Default: the library's, else approximate.",
    ),
]


def _preview_command(name: str, **kwargs):
    def deco(fn):
        return preview_app.command(name, **kwargs)(handle_errors(fn))

    return deco


def _skeleton_note(note: str) -> None:
    if note:
        err(f"note: approximate skeleton ({note})")


@_preview_command("poses")
def poses_cmd(
    table: Annotated[Path, typer.Argument(help="Pose table (sample-poses) or recipe table/folder (sample).")],
    rows: Annotated[str, typer.Option(help="Rows START:STOP (or one ROW), 0-based.")] = "0:64",
    out: Annotated[Path, typer.Option(help="Output PNG.")] = Path("sheet.png"),
    columns: Annotated[int, typer.Option(help="Cells per sheet row.")] = 8,
    world: Annotated[bool, typer.Option("--world", help="Keep each row's root orientation.")] = False,
    body_model: BodyModelOpt = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Draw table rows as stick figures (front and side) on a contact sheet, each labelled with
    sample id, dataset, pose class and whether it was mirrored; T-pose rows are tinted.

    Example:

    \b
        assetkit sample-poses --n 64 --out poses.parquet
        assetkit preview poses poses.parquet --rows 0:16 --out sheet.png
    """
    from ..library import Library
    from ..preview.sheet import parse_rows, pose_sheet

    span = parse_rows(rows)
    lib = Library(Path(library)).require() if library else None  # only for its body model
    result = pose_sheet(table, out, span, library=lib, model=body_model, world=world, columns=columns)
    if json_out:
        emit_json(result.to_dict())
        return
    _skeleton_note(result.skeleton_note)
    typer.echo(
        f"wrote {result.path} ({result.size[0]}x{result.size[1]}): {len(result.rows)} rows, "
        f"{result.mirrored_rows} mirrored, {result.tpose_rows} T-pose; skeleton {result.skeleton}"
    )


@_preview_command("sequence")
def sequence_cmd(
    sequence_id: Annotated[str, typer.Argument(help="Sequence id, e.g. CMU/01/01_01_poses (see `assetkit info`).")],
    out: Annotated[Path, typer.Option(help="Output GIF.")] = Path("clip.gif"),
    fps: Annotated[float, typer.Option(help="Frames per second of the GIF (at most the stored rate).")] = 15.0,
    max_frames: Annotated[int, typer.Option(help="At most this many frames, spread over the sequence.")] = 300,
    body_model: BodyModelOpt = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Animate one stored sequence as stick figures (front and side), as an animated GIF.

    Example:

    \b
        assetkit preview sequence SynthWalk/S001/S001_reach01_poses --fps 10 --max-frames 20 --out clip.gif
    """
    from ..default_library import resolve_library
    from ..preview.clip import sequence_clip

    lib = resolve_library(library)
    result = sequence_clip(lib, sequence_id, out, fps=fps, max_frames=max_frames, model=body_model)
    if json_out:
        emit_json(result.to_dict())
        return
    _skeleton_note(result.skeleton_note)
    typer.echo(
        f"wrote {result.path} ({result.size[0]}x{result.size[1]}): {result.frames} frames at {result.fps:g} fps "
        f"of {result.stored_frames} stored; skeleton {result.skeleton}"
    )
