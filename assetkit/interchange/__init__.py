"""Interchange: one sampled row of a pose or render-recipe table as a file other tools open.

``export_pose(table, row, fmt)`` writes the row as a Meshcapade ``.smpl`` file
(:mod:`.smpl_file`) or a UsdSkel animation (:mod:`.usdskel`); :mod:`.read_row` reads the one
row without reading the table, :mod:`.skeleton` holds the SMPL-H hierarchy and the
approximate rest skeleton of the USD export.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import BadArgument
from .read_row import PoseRow, read_pose_row

FORMATS = ("smpl", "usd")
DEFAULT_SUFFIX = {"smpl": ".smpl", "usd": ".usda"}


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_pose` wrote."""

    path: Path
    format: str
    row: int
    source: Path  # the table file the row came from (the shard, for a recipe folder)
    row_in_file: int
    kind: str  # "poses" or "recipes"
    gender: str
    frame_rate: float
    joints: int  # joints written: 22 body + 2 x 15 hand (+ 2 eyes for usd with eyes)

    def to_dict(self) -> dict:
        return {
            "path": str(self.path),
            "format": self.format,
            "row": self.row,
            "source": str(self.source),
            "row_in_file": self.row_in_file,
            "kind": self.kind,
            "gender": self.gender,
            "frame_rate": self.frame_rate,
            "joints": self.joints,
        }


def default_out(table: str | Path, row: int, fmt: str) -> Path:
    """``<table stem>_row<I>.smpl`` / ``.usda`` in the current folder."""
    stem = Path(table).stem if Path(table).name != "manifest.json" else Path(table).parent.name
    return Path(f"{stem or 'table'}_row{row}{DEFAULT_SUFFIX[fmt]}")


def export_pose(
    table: str | Path, row: int, fmt: str, out: str | Path | None = None, *, eyes: bool = False
) -> ExportResult:
    """Write row ``row`` of ``table`` (pose table, recipe table, or recipe folder) as ``fmt``.

    ``fmt``: ``"smpl"`` (smplcodec, SMPL-H) or ``"usd"`` (UsdSkel; ``eyes`` adds the eye joints).
    ``out`` defaults to :func:`default_out`. Nothing is printed; errors are
    :class:`assetkit.errors.AssetkitError` subclasses naming the file.
    """
    if fmt not in FORMATS:
        raise BadArgument(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    if eyes and fmt != "usd":
        raise BadArgument("eye joints exist only in the usd export (SMPL-H .smpl files have none)")
    pose = read_pose_row(table, row)
    target = Path(out) if out is not None else default_out(table, row, fmt)
    if fmt == "smpl":
        from .smpl_file import write_smpl

        path = write_smpl(pose, target)
        joints = 52
    else:
        from .usdskel import write_usdskel

        path = write_usdskel(pose, target, eyes=eyes)
        joints = 54 if eyes else 52
    return ExportResult(
        path=path,
        format=fmt,
        row=pose.row,
        source=pose.source,
        row_in_file=pose.row_in_file,
        kind=pose.kind,
        gender=pose.gender,
        frame_rate=pose.frame_rate,
        joints=joints,
    )


__all__ = ["FORMATS", "ExportResult", "PoseRow", "default_out", "export_pose", "read_pose_row"]
