"""Contact sheets of posed stick figures: ``assetkit preview poses TABLE --rows 0:64``.

Each cell shows one pose front and side (:mod:`.draw`) with a caption: the sample id and
dataset, then the pose class and whether the row was mirrored. Cells of T-pose rows are
tinted. By default the root orientation is dropped (``world=False``): every body faces the
viewer, which is what one compares when checking T-poses and mirroring; ``world=True`` keeps it.
Translation is never applied on a sheet (each figure stands in its own cell).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..atomic import atomic_write_bytes
from ..errors import BadArgument
from ..library import Library
from . import draw as D
from .fk import APPROXIMATE, Skeleton, forward_kinematics, skeleton_for

MAX_SHEET_ROWS = 1024  # a sheet is for looking at; 1,024 cells is already 40 Mpixel
SCALE = 60.0  # output pixels per metre
VIEW_WIDTH = {"front": 1.9, "side": 1.1}  # metres of image plane per view
CELL_HEIGHT_M = 2.0  # metres of image plane: head top to below the feet
ORIGIN_FROM_TOP_M = 0.68  # where the model origin (y = 0) sits below the cell's top
CAPTION_PX = 30
PAD_PX = 6
HEADER_PX = 22
LEGEND = "front: seen from the front · side: seen from the body's right · body's left blue, right red"


@dataclass
class Cell:
    """One figure: ``joints`` (54, 3) metres, caption lines, whether to tint it as a T-pose."""

    joints: np.ndarray
    caption: list[str]
    tpose: bool = False


@dataclass
class SheetResult:
    """What a sheet holds: output path, rows drawn, counts, and the skeleton it used."""

    path: Path
    rows: list[int]
    tpose_rows: int
    mirrored_rows: int
    skeleton: str
    skeleton_note: str = ""
    size: tuple[int, int] = (0, 0)
    labels: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "path": str(self.path),
            "rows": [self.rows[0], self.rows[-1] + 1] if self.rows else [],
            "drawn": len(self.rows),
            "tpose_rows": self.tpose_rows,
            "mirrored_rows": self.mirrored_rows,
            "skeleton": self.skeleton,
            "skeleton_note": self.skeleton_note,
            "size": list(self.size),
        }


def parse_rows(text: str) -> tuple[int, int]:
    """``"0:64"`` -> (0, 64); ``"12"`` -> (12, 13). Raises :class:`BadArgument` naming the form."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            start, stop = int(a or 0), int(b)
        else:
            start = int(text)
            stop = start + 1
    except ValueError:
        raise BadArgument(f"--rows must be START:STOP or ROW (integers), got {text!r}") from None
    if start < 0 or stop <= start:
        raise BadArgument(f"--rows {text!r} is empty or negative; need 0 <= START < STOP")
    if stop - start > MAX_SHEET_ROWS:
        raise BadArgument(f"--rows {text!r} asks for {stop - start} cells; a sheet holds at most {MAX_SHEET_ROWS}")
    return start, stop


def fit_text(draw: ImageDraw.ImageDraw, text: str, width: float, font) -> str:
    """``text`` cut with an ellipsis to fit ``width`` pixels (never wrapped)."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


def cell_size() -> tuple[int, int]:
    """(width, height) of one cell in output pixels."""
    w = int(round(sum(VIEW_WIDTH.values()) * SCALE)) + 2 * PAD_PX
    h = int(round(CELL_HEIGHT_M * SCALE)) + CAPTION_PX + PAD_PX
    return w, h


def render_cells(
    cells: list[Cell], parents: np.ndarray, columns: int = 8, title: str = "", legend: bool = True
) -> Image.Image:
    """A grid of :class:`Cell` figures, ``columns`` per row, under a header line (``title``
    and the colour legend), as an RGB image."""
    if not cells:
        raise BadArgument("nothing to draw: no rows")
    columns = max(1, min(columns, len(cells)))
    ss = D.SUPERSAMPLE
    cw, ch = cell_size()
    nrows = (len(cells) + columns - 1) // columns
    image = Image.new("RGB", (cw * columns * ss, (ch * nrows + HEADER_PX) * ss), D.BACKGROUND)
    draw = ImageDraw.Draw(image)
    font = D.font(11 * ss)
    small = D.font(10 * ss)
    scale = SCALE * ss
    tint = "tinted: T-pose" if any(c.tpose for c in cells) else ""
    header = " · ".join(t for t in (title, LEGEND if legend else "", tint) if t)
    draw.text(
        (PAD_PX * ss, 5 * ss), fit_text(draw, header, (cw * columns - 2 * PAD_PX) * ss, font), fill=D.TEXT, font=font
    )
    for i, cell in enumerate(cells):
        x0, y0 = (i % columns) * cw * ss, ((i // columns) * ch + HEADER_PX) * ss
        if cell.tpose:
            draw.rectangle([x0, y0, x0 + cw * ss - 1, y0 + ch * ss - 1], fill=D.TPOSE_BACKGROUND)
        draw.rectangle([x0, y0, x0 + cw * ss - 1, y0 + ch * ss - 1], outline=(225, 225, 225), width=ss)
        left = float(x0 + PAD_PX * ss)
        floor = float(cell.joints[:, 1].min()) - 0.02
        for view in D.VIEWS:
            vw = VIEW_WIDTH[view] * scale
            frame = D.Frame((left + vw / 2, y0 + ORIGIN_FROM_TOP_M * scale + PAD_PX * ss), scale)
            points = D.project(cell.joints, view)
            points = points - np.array([points[0, 0], 0.0])  # pelvis centred across the view
            D.draw_figure(draw, points, parents, frame, width=2.2 * ss, floor_y=floor)
            draw.text((left + 2 * ss, y0 + 2 * ss), view, fill=(150, 150, 150), font=small)
            left += vw
        ty = y0 + (PAD_PX + CELL_HEIGHT_M * SCALE) * ss
        for k, line in enumerate(cell.caption[:2]):
            text = fit_text(draw, line, (cw - 2 * PAD_PX) * ss, font)
            draw.text((x0 + PAD_PX * ss, ty + k * 13 * ss), text, fill=D.TEXT, font=font)
    return D.finish(image)


def png_bytes(image: Image.Image) -> bytes:
    """PNG bytes without a timestamp (the same image gives the same bytes)."""
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def _caption(labels: dict, row: int) -> tuple[list[str], bool, bool]:
    sid = labels.get("sample_id", row)
    dataset = labels.get("dataset") or "?"
    klass = labels.get("pose_class")
    mirrored = bool(labels.get("mirrored"))
    tpose = bool(labels.get("is_tpose"))
    second = f"class {klass}" if klass not in (None, "") else "class ?"
    if tpose:
        second += " T-pose"
    second += " · mirrored" if mirrored else " · not mirrored"
    return [f"#{sid} {dataset}", second], tpose, mirrored


def pose_sheet(
    table: str | Path,
    out: str | Path,
    rows: tuple[int, int] = (0, 64),
    *,
    library: Library | None = None,
    model: str | Path | None = None,
    world: bool = False,
    columns: int = 8,
    skeleton: Skeleton | None = None,
) -> SheetResult:
    """Draw rows ``rows`` = (start, stop) of a pose or recipe table as a contact sheet PNG at ``out``.

    The skeleton is :func:`~assetkit.preview.fk.skeleton_for` (``model``, else ``library``'s body
    model, else approximate). Rows past the table's end are dropped (an empty range is an error).
    """
    from ..interchange.read_row import read_pose_rows

    start, stop = rows
    if columns < 1:
        raise BadArgument(f"--columns must be at least 1, got {columns}")
    skel = skeleton if skeleton is not None else skeleton_for(library, model)
    got = read_pose_rows(table, start, stop)
    poses = np.stack([r.full_pose() for r, _ in got])
    joints = forward_kinematics(poses, skel, root=world)
    cells, tposes, mirrors = [], 0, 0
    for (row, labels), j in zip(got, joints, strict=True):
        caption, tpose, mirrored = _caption(labels, row.row)
        cells.append(Cell(j, caption, tpose))
        tposes += tpose
        mirrors += mirrored
    title = f"{Path(table).name} rows {got[0][0].row}:{got[-1][0].row + 1}"
    title += " · root orientation kept" if world else " · facing the viewer"
    title += f" · skeleton: {Path(skel.source).name if skel.source != APPROXIMATE else 'approximate'}"
    image = render_cells(cells, skel.parents, columns, title)
    path = Path(out)
    atomic_write_bytes(path, png_bytes(image))
    return SheetResult(
        path, [r.row for r, _ in got], tposes, mirrors, skel.source, skel.note, image.size, [lab for _, lab in got]
    )
