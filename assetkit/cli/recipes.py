"""``assetkit sample``: render recipes, sharded for a render farm."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from ..poses.tpose import DEFAULT_TPOSE_THRESHOLD
from .app import (
    JsonOpt,
    LibraryOpt,
    Metric,
    SchedulerOpt,
    WorkersOpt,
    command,
    emit_json,
    open_lib,
    progress_sink,
    reported_warnings,
)
from .poses import (
    BalanceOpt,
    ClassifySeedOpt,
    ClassifySubsampleOpt,
    ComponentsOpt,
    ExpressionPowerOpt,
    HandSpliceProbOpt,
    InterestPowerOpt,
    MirrorProbOpt,
    ShardIndexOpt,
    TposeThresholdOpt,
    TposeWeightOpt,
)


@command("sample")
def sample_cmd(
    library: LibraryOpt = None,
    n: Annotated[int, typer.Option("--n", help="Rows (images).")] = 100_000,
    seed: Annotated[int, typer.Option(help="Table seed; each row's own seed derives from it.")] = 0,
    out: Annotated[Path, typer.Option(help="Output folder: shards and manifest.json.")] = Path("recipes"),
    shards: Annotated[int, typer.Option(help="Parquet shards of near-equal size (one per render worker).")] = 1,
    frames_per_identity: Annotated[int, typer.Option(help="Rows per identity, each with its own pose.")] = 1,
    gender_mix: Annotated[str, typer.Option(help="Weights male,female,neutral.")] = "1,1,1",
    max_delta: Annotated[
        float | None, typer.Option(help="Skin-tone bound for face/body matching (default: the metric's).")
    ] = None,
    metric: Annotated[Metric, typer.Option(help="Skin-tone difference: redmean ΔC or ciede2000 ΔE00.")] = "redmean",
    outfit_config: Annotated[Path | None, typer.Option(help="Outfit probabilities file (JSON/TOML).")] = None,
    prob: Annotated[
        list[str] | None, typer.Option("--prob", help="Outfit probability override NAME=P (repeatable).")
    ] = None,
    outfit_per_frame: Annotated[bool, typer.Option(help="A new outfit for every row, not per identity.")] = False,
    body_sd: Annotated[float, typer.Option(help="Scale of the body-shape draws.")] = 1.0,
    usd: Annotated[bool, typer.Option("--usd", help="Also write a USD layer per shard.")] = False,
    shard_index: ShardIndexOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    processes: Annotated[
        int | None,
        typer.Option(
            help="Local processes writing shards at once (default: one per core, for 2+ shards of >= 250,000 rows "
            "each and no --usd; 1: all in this process). Same bytes either way.",
            show_default=False,
        ),
    ] = None,
    scene_config: Annotated[
        Path | None,
        typer.Option(help="Environment/camera/hair distributions file (JSON/TOML; docs/environments-hair.md)."),
    ] = None,
    framing: Annotated[
        Literal["body", "face", "hands"] | None,
        typer.Option(help="What the camera frames: body (pelvis), face (head) or hands.", show_default=False),
    ] = None,
    image_width: Annotated[int | None, typer.Option(help="Image width in pixels (default 256).")] = None,
    image_height: Annotated[int | None, typer.Option(help="Image height in pixels (default 256).")] = None,
    scene: Annotated[
        bool, typer.Option("--scene/--no-scene", help="Environment, camera and hair columns (on by default).")
    ] = True,
    tpose_weight: TposeWeightOpt = 0.05,
    interest_power: InterestPowerOpt = 1.0,
    balance: BalanceOpt = "none",
    mirror_prob: MirrorProbOpt = 0.5,
    hand_splice_prob: HandSpliceProbOpt = 0.0,
    expression_power: ExpressionPowerOpt = 1.0,
    components: ComponentsOpt = 8,
    classify_seed: ClassifySeedOpt = 0,
    classify_subsample: ClassifySubsampleOpt = 200_000,
    tpose_threshold: TposeThresholdOpt = DEFAULT_TPOSE_THRESHOLD,
    json_out: JsonOpt = False,
) -> None:
    """One row per image: identity, skin, outfit, hair, pose, hands, expression, environment and camera.

    Example:

    
        assetkit sample --n 1000 --seed 0 --shards 2 --frames-per-identity 4 --framing face --out recipes
    """
    from ..arrow_arrays import prefer_system_pool
    from ..clothing.outfits import OutfitConfig
    from ..malloc import tune_for_chunks
    from ..recipes.scene import SceneConfig
    from ..recipes.shards import check_processes
    from .clothing import _parse_probs

    prefer_system_pool()  # before anything imports pyarrow (docs/benchmarks.md)
    tune_for_chunks()  # large arrays back to the OS when freed, small ones kept, two heaps (assetkit.malloc)
    lib = open_lib(library)
    probs = None
    if outfit_config is not None or prob:
        cfg = OutfitConfig.from_file(outfit_config) if outfit_config is not None else OutfitConfig()
        if prob:
            cfg = cfg.with_overrides(_parse_probs(prob))
        probs = dict(cfg.probabilities)
    scene_cfg = SceneConfig.from_file(scene_config) if scene_config is not None else SceneConfig()
    scene_cfg = scene_cfg.with_overrides(
        {"camera": {"framing": framing, "image_width": image_width, "image_height": image_height}}
    )
    options = dict(
        shards=shards,
        frames_per_identity=frames_per_identity,
        gender_mix=gender_mix,
        max_delta=max_delta,
        metric=metric,
        outfit_probabilities=probs,
        outfit_per_frame=outfit_per_frame,
        body_sd=body_sd,
        scene=scene_cfg,
        scene_columns=scene,
        pose=dict(
            tpose_weight=tpose_weight,
            interest_power=interest_power,
            balance=balance,
            mirror_prob=mirror_prob,
            hand_splice_prob=hand_splice_prob,
            expression_power=expression_power,
            components=components,
            classify_seed=classify_seed,
            classify_subsample=classify_subsample,
            tpose_threshold=tpose_threshold,
        ),
    )
    from ..cluster import check_cluster_options, dask_client

    check_cluster_options(workers, scheduler)
    check_processes(processes, cluster=workers is not None or scheduler is not None)  # before a cluster starts
    with reported_warnings(), progress_sink() as sink:
        with dask_client(workers, scheduler) as client:
            result = lib.sample_recipes(
                n,
                seed,
                out=out,
                usd=usd,
                progress=sink,
                client=client,
                shard_index=shard_index,
                processes="auto" if processes is None else processes,
                **options,
            )
    m = result.manifest
    if json_out:
        emit_json(result.to_dict())
        return
    if shard_index is not None:
        typer.echo(
            f"wrote shard {shard_index} of {shards} ({m['shards'][0]['rows'][1] - m['shards'][0]['rows'][0]:,} "
            f"rows) to {result.out_dir}; run `assetkit merge-manifest {result.out_dir}` once every shard is written"
        )
        return
    typer.echo(
        f"wrote {m['rows']:,} rows ({m['identities']:,} identities) in {len(m['shards'])} shard(s) to {result.out_dir}"
    )
    g = m["counts"]["gender"]
    typer.echo(
        f"identities: male {g['male']:,}, female {g['female']:,}, neutral {g['neutral']:,}; "
        f"skin within bound in {m['counts']['within_bound'] / m['rows']:.1%} of rows"
    )


@command("merge-manifest")
def merge_manifest_cmd(
    out: Annotated[
        Path, typer.Argument(help="Recipe or pose-shard folder holding the shards written with --shard-index.")
    ],
    json_out: JsonOpt = False,
) -> None:
    """Assemble manifest.json from the shard manifests of `sample` or `sample-poses` --shard-index runs.

    The result is byte-identical to one `assetkit sample --shards K` (or `sample-poses --shards K`) run.

    Example:

    \b
        assetkit sample --n 100 --shards 2 --shard-index 0 --out rec
        assetkit sample --n 100 --shards 2 --shard-index 1 --out rec
        assetkit merge-manifest rec
    """
    from ..api import merge_manifest

    result = merge_manifest(out)
    if json_out:
        emit_json(result.to_dict())
        return
    m = result.manifest
    typer.echo(f"merged {len(m['shards'])} shards ({m['rows']:,} rows) into {result.out_dir / 'manifest.json'}")
