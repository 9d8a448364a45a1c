"""``assetkit sample-clothing``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import FormatOpt, Gender, JsonOpt, LibraryOpt, command, emit_json, open_lib


def _parse_probs(items: list[str]) -> dict[str, float]:
    from ..errors import BadArgument

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise BadArgument(f"--prob expects NAME=P (e.g. gloves=0.2), got {item!r}") from None
        if not sep:
            raise BadArgument(f"--prob expects NAME=P (e.g. gloves=0.2), got {item!r}")
    return out


@command("sample-clothing")
def sample_clothing_cmd(
    library: LibraryOpt = None,
    n: Annotated[
        int | None,
        typer.Option(
            "--n", help="Outfits (rows) to sample. Default 100000, or one per row of --identities.", show_default=False
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed: same library, options and seed give the same bytes.")] = 0,
    out: Annotated[Path, typer.Option(help="Output table.")] = Path("outfits.parquet"),
    fmt: FormatOpt = None,
    config: Annotated[Path | None, typer.Option(help='JSON or TOML file: {"probabilities": {name: p}}.')] = None,
    prob: Annotated[
        list[str] | None,
        typer.Option(
            "--prob",
            help="Override one probability, NAME=P; names: one_piece gloves watch bracelet ring "
            "headwear facewear glasses. Repeatable; wins over --config.",
        ),
    ] = None,
    gender: Annotated[
        Gender | None,
        typer.Option(
            help="Gender of every identity: only garments that fit it. Default: not given.", show_default=False
        ),
    ] = None,
    identities: Annotated[
        Path | None,
        typer.Option(
            help="Identity table (e.g. from sample-identities): one outfit per row, fitted to its gender column."
        ),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Sample outfits: one top and bottom (or one-piece) plus optional accessories per row.

    Rules: no ring or bracelet on a gloved hand, one watch per wrist at most, one facewear
    item, no garments in UV coverage conflict, gender fit respected when --gender or
    --identities gives it.

    Example:

    
        assetkit sample-clothing --n 1000 --gender female --prob glasses=0.4 --out outfits.parquet
    """
    result = open_lib(library).sample_clothing(
        n,
        seed,
        out=out,
        fmt=fmt,
        probabilities=_parse_probs(prob) if prob else None,
        config=config,
        gender=gender,
        identities=identities,
    )
    if json_out:
        emit_json(
            {
                "path": str(result.path),
                "rows": result.rows,
                "slot_counts": result.slot_counts,
                "metadata": result.metadata,
            }
        )
        return
    typer.echo(f"{result.path}: {result.rows:,} outfits")
    for slot, count in result.slot_counts.items():
        share = count / result.rows if result.rows else 0.0
        typer.echo(f"  {slot:15s} {count:>9,} ({share:.1%})")
