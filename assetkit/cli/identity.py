"""``assetkit identity fit-body | transfer-betas | fit-face`` and ``assetkit sample-identities``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import JsonOpt, LibraryOpt, app, command, emit_json, err, handle_errors, progress_sink

identity_app = typer.Typer(
    name="identity",
    help="Fit and use identity models: gendered→neutral body shape transfer, face identity Gaussians.",
    no_args_is_help=True,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(identity_app, name="identity")

LockTimeoutOpt = Annotated[float, typer.Option(help="Seconds to wait for another writer of the library.")]


def _identity_command(name: str, **kwargs):
    def deco(fn):
        return identity_app.command(name, **kwargs)(handle_errors(fn))

    return deco


@_identity_command("fit-body")
def fit_body_cmd(
    male: Annotated[Path | None, typer.Option(help="Male SMPL-H model .npz.")] = None,
    female: Annotated[Path | None, typer.Option(help="Female SMPL-H model .npz.")] = None,
    neutral: Annotated[Path | None, typer.Option(help="Neutral SMPL-H model .npz.")] = None,
    samples: Annotated[int, typer.Option(help="Random shapes β_g ~ N(0, I) for the transfer-error report.")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of the transfer-error report's shapes.")] = 0,
    library: LibraryOpt = None,
    lock_timeout: LockTimeoutOpt = 60.0,
    json_out: JsonOpt = False,
) -> None:
    """Fit the map from male/female betas to neutral betas and store it in the library.

    Without model files, the embedded default library's synthetic models are used. Reports
    the fit residuals and, per gender, the RMS and max rest-pose vertex distance (mm) between
    the gendered shape and its neutral transfer.
    """
    from ..default_library import resolve_library
    from ..identity.fits import fit_body_into

    lib = resolve_library(library)
    stored = fit_body_into(
        lib, {"male": male, "female": female, "neutral": neutral}, samples=samples, seed=seed, lock_timeout=lock_timeout
    )
    if json_out:
        emit_json({"path": str(stored.path), "fit_hash": stored.fit_hash, **stored.fit.report()})
        return
    fit = stored.fit
    typer.echo(f"{stored.path}: body transfer fit {stored.fit_hash}")
    n = fit.inputs["neutral"]
    typer.echo(f"  neutral {n['name']}: {n['vertices']} vertices, {n['betas']} betas")
    for g, t in fit.genders.items():
        r, e = t.residuals, t.transfer_error
        typer.echo(
            f"  {g} ({fit.inputs[g]['name']}, {t.matrix.shape[0]} betas): template residual "
            f"{r['template_rms_mm']:.3f} mm RMS ({r['template_relative']:.2%} of the offset), basis "
            f"residual up to {max(r['basis_relative']):.2%}; transfer error over {e['samples']} random shapes "
            f"{e['rms_mm']:.3f} mm RMS, {e['max_mm']:.3f} mm max"
        )


@_identity_command("transfer-betas", context_settings={"ignore_unknown_options": True})
def transfer_betas_cmd(
    betas: Annotated[
        list[float] | None,
        typer.Argument(
            help="Gendered betas (fewer than the model has: the rest are 0). Negative values need no quoting.",
            show_default=False,
        ),
    ] = None,
    gender: Annotated[
        str | None,
        typer.Option(
            help="Gender of the betas: male, female or neutral (neutral "
            "passes them through). Default: the --from-file's."
        ),
    ] = None,
    from_file: Annotated[
        Path | None,
        typer.Option(
            help="Take the betas (and gender) from an AMASS/MoSh file: shape.npz, *_stagei.npz, *_poses.npz, ..."
        ),
    ] = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Convert gendered betas (for example an AMASS subject's) to neutral betas and print them."""
    from ..default_library import resolve_library
    from ..errors import BadArgument
    from ..identity.fits import betas_from_file, betas_length_note, to_neutral_betas

    if from_file is not None:
        if betas:
            raise BadArgument("give betas either on the command line or with --from-file, not both")
        betas, file_gender = betas_from_file(from_file)
        gender = gender or file_gender
    if betas is None or len(betas) == 0:
        raise BadArgument("no betas given: pass them as arguments or with --from-file")
    if gender is None:
        raise BadArgument("--gender is required (male, female or neutral)")
    lib = resolve_library(library)
    note = betas_length_note(lib, gender, betas)
    if note:
        err(f"note: {note}")
    out = [float(x) for x in to_neutral_betas(lib, gender, betas)]
    if json_out:
        emit_json(out)
    else:
        typer.echo(" ".join(f"{x:.6g}" for x in out))


@_identity_command("fit-face")
def fit_face_cmd(
    table: Annotated[
        Path | None,
        typer.Argument(
            help="Face identity table (Parquet, CSV or npz) with a gender "
            "column; default: the embedded default library's."
        ),
    ] = None,
    shrinkage: Annotated[
        str, typer.Option(help="auto (Ledoit-Wolf when rows < 10 × dims), ledoit-wolf or none.")
    ] = "auto",
    library: LibraryOpt = None,
    lock_timeout: LockTimeoutOpt = 60.0,
    json_out: JsonOpt = False,
) -> None:
    """Fit face identity Gaussians (mean, full covariance) for male, female and everyone."""
    from ..default_library import resolve_library
    from ..identity.fits import fit_face_into

    stored = fit_face_into(resolve_library(library), table, shrinkage=shrinkage, lock_timeout=lock_timeout)
    if json_out:
        emit_json({"path": str(stored.path), "fit_hash": stored.fit_hash, **stored.fit.report()})
        return
    fit = stored.fit
    typer.echo(f"{stored.path}: face Gaussians {stored.fit_hash}")
    typer.echo(
        f"  table {fit.table['name']}: {fit.table['rows']} rows × {fit.dims} coefficients; labels "
        + ", ".join(f"{k} {v}" for k, v in fit.table["label_counts"].items())
    )
    for k, f in fit.fits.items():
        how = f"Ledoit-Wolf shrinkage {f.shrinkage:.3f}" if f.method == "ledoit-wolf" else "empirical, no shrinkage"
        jitter = f", jitter {f.jitter:.3g}" if f.jitter else ""
        typer.echo(
            f"  {k}: {f.rows} rows, {how}{jitter}; min eigenvalue {f.min_eigenvalue:.3g}, "
            f"condition {f.condition_number:.3g}"
        )


@command("sample-identities")
def sample_identities_cmd(
    n: Annotated[int, typer.Option("--n", help="Number of identities.")],
    seed: Annotated[int, typer.Option(help="Random seed (same library fits + args + seed: same bytes).")] = 0,
    gender_mix: Annotated[
        str, typer.Option(help="Weights male,female,neutral; counts are split exactly as far as integers allow.")
    ] = "1,1,1",
    body_sd: Annotated[float, typer.Option(help="Scale of the body shape draws β ~ N(0, sd² I).")] = 1.0,
    out: Annotated[Path, typer.Option(help="Output table (.parquet, .csv or .jsonl).")] = Path("identities.parquet"),
    fmt: Annotated[str | None, typer.Option("--format", help="parquet, csv or jsonl (default: from --out).")] = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Sample identities: gender, neutral-space body betas and a face identity per row."""
    from ..default_library import resolve_library
    from ..identity.sample import write_identities

    lib = resolve_library(library)
    with progress_sink() as sink:
        result = write_identities(
            lib, out, n, seed=seed, gender_mix=gender_mix, body_sd=body_sd, fmt=fmt, progress=sink
        )
    if json_out:
        emit_json(result.to_dict())
    else:
        counts = ", ".join(f"{k} {v}" for k, v in result.counts.items())
        typer.echo(f"{result.path}: {result.rows} identities ({counts})")
