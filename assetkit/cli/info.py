"""``assetkit info``."""

from __future__ import annotations

import typer

from .app import JsonOpt, LibraryOpt, command, emit_json, open_lib


@command("info")
def info_cmd(library: LibraryOpt = None, json_out: JsonOpt = False) -> None:
    """Summarise the library: sequences, frames, hours, datasets, hand coverage, libraries.

    Example:

    
        assetkit info --json
    """
    info = open_lib(library).info()
    if json_out:
        emit_json(info)
        return
    p = info["poses"]
    typer.echo(f"library {info['library']}")
    typer.echo(f"  content hash {info['content_hash']}")
    at = f" at {p['stored_fps']} fps" if p["frames"] else ""  # no rate to show in a library without sequences
    typer.echo(
        f"  poses: {p['sequences']} sequences, {p['frames']:,} frames{at}, "
        f"{p['hours']:.2f} h; hands captured in {p['hands_captured_sequences']} sequences "
        f"({p['hands_captured_frame_share']:.0%} of frames)"
    )
    for name, d in p["datasets"].items():
        typer.echo(
            f"    {name}: {d['sequences']} sequences, {d['frames']:,} frames, {d['hours']:.2f} h, "
            f"hands captured {d['hands_captured_sequences']}/{d['sequences']}"
        )
    typer.echo(f"  hand libraries: {p['hand_libraries']}; expression libraries: {p['expression_libraries']}")
    for domain, summary in info.items():
        if domain in ("library", "content_hash", "poses"):
            continue
        flat = {k: v for k, v in summary.items() if not isinstance(v, dict)}
        typer.echo(f"  {domain}: " + ", ".join(f"{k} {_text(v)}" for k, v in flat.items()))
        for key, value in summary.items():
            if isinstance(value, dict):
                typer.echo(f"    {key}: " + ", ".join(f"{k} {_text(v)}" for k, v in value.items()))


def _text(value) -> str:
    """A summary value in one line: dicts as ``k=v`` lists, lists comma-separated."""
    if isinstance(value, dict):
        return "(" + " ".join(f"{k}={_text(v)}" for k, v in value.items()) + ")"
    if isinstance(value, list | tuple):
        return ",".join(_text(v) for v in value) if value else "-"
    return str(value)
