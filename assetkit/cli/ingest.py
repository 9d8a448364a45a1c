"""``assetkit ingest``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..budgets import DEFAULT_MAX_FRAMES
from .app import EXIT_REJECTED, JsonOpt, LibraryOpt, SchedulerOpt, command, emit_json, err, open_lib, progress_sink


@command("ingest")
def ingest_cmd(
    sources: Annotated[
        list[Path] | None,
        typer.Argument(
            help="Files or folders to ingest (AMASS/MoSh mocap, MANO hand "
            "libraries, expression libraries, texture, clothing and hair roots, environments/ folders "
            "of .exr/.hdr maps). None: only create the "
            "library, or migrate an existing one to the current catalog schema."
        ),
    ] = None,
    library: LibraryOpt = None,
    fps: Annotated[float, typer.Option(help="Frame rate to store pose sequences at.")] = 30.0,
    dataset: Annotated[
        str | None,
        typer.Option(help="Dataset name for all pose files (default: the first folder under each ingested path)."),
    ] = None,
    source_fps: Annotated[float | None, typer.Option(help="Frame rate of files that do not carry one.")] = None,
    max_frames: Annotated[
        int, typer.Option(help="Most frames one sequence may store after resampling; longer files are rejected.")
    ] = DEFAULT_MAX_FRAMES,
    face_mask: Annotated[Path | None, typer.Option(help="Skin mask image for face textures without their own.")] = None,
    body_mask: Annotated[Path | None, typer.Option(help="Skin mask image for body textures without their own.")] = None,
    lock_timeout: Annotated[float, typer.Option(help="Seconds to wait for another writer of the library.")] = 60.0,
    threads: Annotated[int, typer.Option(help="Reader threads in this process.")] = 2,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="Read, check and resample pose files and decode texture sets on a local Dask cluster of N "
            "worker processes (assetkit[dask]).",
            show_default=False,
        ),
    ] = None,
    scheduler: SchedulerOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Read source assets into the library's catalogs and frame store.

    Each bad file gets a one-line error naming it; the others are ingested. Exits 1 when
    anything was rejected, 2 when the library itself could not be written.

    Example:

    
        assetkit ingest ~/AMASS ~/mano ~/textures ~/clothing --library mylib --fps 30
    """
    if library is None:  # checked here too, before the default library is built only to be refused
        from ..errors import ReadOnlyLibrary

        raise ReadOnlyLibrary(
            "ingest needs a target: pass --library DIR (or set $ASSETKIT_LIBRARY); the embedded "
            "default library is generated and read-only"
        )
    lib = open_lib(library, create=True)
    from ..cluster import check_cluster_options, dask_client

    check_cluster_options(workers, scheduler)
    with progress_sink() as sink, dask_client(workers, scheduler) as client:
        report = lib.ingest(
            sources or [],  # no sources: migrate the catalogs only
            fps=fps,
            dataset=dataset,
            source_fps=source_fps,
            max_frames=max_frames,
            face_mask=face_mask,
            body_mask=body_mask,
            lock_timeout=lock_timeout,
            workers=threads,
            progress=sink,
            client=client,
        )
    for o in report.rejected:
        err(f"rejected: {o.path}: {o.message}")
    if json_out:
        emit_json({"library": str(lib.root), **report.to_dict()})
    else:
        counts = report.counts
        summary = ", ".join(f"{counts.get(k, 0)} {k}" for k in ("ingested", "unchanged", "rejected")) + "".join(
            f", {v} {k}" for k, v in counts.items() if k not in ("ingested", "unchanged", "rejected")
        )
        typer.echo(f"{lib.root}: {summary}")
        reasons: dict[str, int] = {}
        for o in report.rejected:
            reasons[o.error] = reasons.get(o.error, 0) + 1
        if reasons:
            typer.echo("rejected by reason: " + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())))
    if not report.ok:
        raise typer.Exit(EXIT_REJECTED)
