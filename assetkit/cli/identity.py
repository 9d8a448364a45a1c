"""``assetkit identity fit-body | transfer-betas | fit-face`` and ``assetkit sample-identities``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from .app import (
    TYPER_SETTINGS,
    FormatOpt,
    Gender,
    JsonOpt,
    LibraryOpt,
    app,
    command,
    emit_json,
    err,
    handle_errors,
    help_when_bare,
    open_lib,
    progress_sink,
)

identity_app = typer.Typer(
    name="identity",
    help="Fit and use identity models: gendered→neutral body shape transfer, face identity Gaussians.",
    add_completion=False,
    **TYPER_SETTINGS,
)
app.add_typer(identity_app, name="identity")


@identity_app.callback()
def _identity(ctx: typer.Context) -> None:
    """Fit and use identity models: gendered→neutral body shape transfer, face identity Gaussians."""
    help_when_bare(ctx)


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

    Example:

    
        assetkit identity fit-body --library mylib --male m.npz --female f.npz --neutral n.npz
    """
    stored = open_lib(library).fit_body(male, female, neutral, samples=samples, seed=seed, lock_timeout=lock_timeout)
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
        Gender | None,
        typer.Option(
            help="Gender of the betas (neutral passes them through). Default: the --from-file's.",
            case_sensitive=False,
            show_default=False,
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
    """Convert gendered betas (for example an AMASS subject's) to neutral betas and print them.

    Example:

    
        assetkit identity transfer-betas --gender female 0.5 -1.2
    """
    from ..errors import BadArgument
    from ..identity.fits import betas_from_file, betas_length_note

    values: list[float] | None = betas
    given: str | None = gender
    if from_file is not None:
        if betas:
            raise BadArgument("give betas either on the command line or with --from-file, not both")
        from_betas, file_gender = betas_from_file(from_file)
        values, given = [float(x) for x in from_betas], gender or file_gender
    if values is None or len(values) == 0:
        raise BadArgument("no betas given: pass them as arguments or with --from-file")
    if given is None:
        raise BadArgument("--gender is required (male, female or neutral)")
    lib = open_lib(library)
    note = betas_length_note(lib.folder, given, values)
    if note:
        err(f"note: {note}")
    out = lib.transfer_betas(given, values)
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
        Literal["auto", "ledoit-wolf", "none"],
        typer.Option(help="Covariance shrinkage: auto (Ledoit-Wolf when rows < 10 × dims), ledoit-wolf or none."),
    ] = "auto",
    library: LibraryOpt = None,
    lock_timeout: LockTimeoutOpt = 60.0,
    json_out: JsonOpt = False,
) -> None:
    """Fit face identity Gaussians (mean, full covariance) for male, female and everyone.

    Example:

    
        assetkit identity fit-face faces.parquet --library mylib --shrinkage auto
    """
    stored = open_lib(library).fit_face(table, shrinkage=shrinkage, lock_timeout=lock_timeout)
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
    fmt: FormatOpt = None,
    library: LibraryOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Sample identities: gender, neutral-space body betas and a face identity per row.

    Example:

    
        assetkit sample-identities --n 300 --gender-mix 1,1,1 --out identities.parquet
    """
    lib = open_lib(library)
    with progress_sink() as sink:
        result = lib.sample_identities(n, seed, out=out, fmt=fmt, gender_mix=gender_mix, body_sd=body_sd, progress=sink)
    if json_out:
        emit_json(result.to_dict())
    else:
        counts = ", ".join(f"{k} {v}" for k, v in result.counts.items())
        typer.echo(f"{result.path}: {result.rows} identities ({counts})")
