"""``assetkit sample-clothing``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import JsonOpt, LibraryOpt, command, emit_json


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
    fmt: Annotated[str | None, typer.Option("--format", help="parquet | csv | jsonl (default: from --out).")] = None,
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
        str | None,
        typer.Option(
            help="Gender of every identity (male | female | neutral): only garments that fit it. Default: not given."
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
    """
    from ..clothing.outfits import OutfitConfig, write_outfit_table
    from ..default_library import resolve_library
    from ..errors import BadArgument

    if n is not None and n < 0:
        raise BadArgument(f"--n must be >= 0, got {n}")
    if n is None and identities is None:
        n = 100_000
    cfg = OutfitConfig.from_file(config) if config is not None else OutfitConfig()
    if prob:
        cfg = cfg.with_overrides(_parse_probs(prob))
    lib = resolve_library(library)
    result = write_outfit_table(lib, n, seed, out, cfg, gender=gender, fmt=fmt, identities=identities)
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
