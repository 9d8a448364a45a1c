"""The public Python API: open a library, read its catalogs, ingest, check and sample.

Everything the ``assetkit`` command does is a call into this module (the CLI only parses
options, shows progress, prints and maps errors to exit codes), so a script gets the same
results, the same errors (:class:`assetkit.errors.AssetkitError`) and the same safety:

- the embedded default library (``open_library()``) is a generated cache: ingest and identity
  fits refuse it (:class:`~assetkit.errors.ReadOnlyLibrary`); derived data the samplers keep
  (pose classes) may still be written there;
- every write takes the library's lock (``lock_timeout`` seconds, then
  :class:`~assetkit.errors.LibraryLocked`).

Both are :class:`assetkit.library.Library` policies (its ``lock``), so this module and every
other writer obey the same rules.

Samplers return a ``pyarrow.Table`` when given no output path (its schema metadata holds the
provenance under ``b"assetkit"``, as a written Parquet file does), else the writer's result
object. Importing this module loads no heavy dependency (pxr, scikit-learn, colour-science,
OpenImageIO): each method imports what it needs.

>>> import assetkit
>>> lib = assetkit.open_library()          # the embedded default library
>>> table = lib.sample_poses(n=4, seed=1)  # no out=: a pyarrow.Table
>>> table.num_rows, table.column_names[:3]
(4, ['sample_id', 'dataset', 'sequence_id'])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import BadArgument, LibraryError
from .library import Library as LibraryFolder
from .progress import NULL_PROGRESS, ProgressSink

if TYPE_CHECKING:
    import pyarrow as pa

    from .ingest import IngestReport
    from .qa.run import QAReport
    from .recipes.params import RecipeParams
    from .recipes.shards import RecipeResult
    from .sharding import ShardsResult

PathLike = str | Path  # what the layers below take


@dataclass(frozen=True)
class DomainView:
    """One domain of a library (as declared in :mod:`assetkit.domains`): ``catalog`` (the
    domain's catalog object, read on access) and :meth:`summary` (its ``assetkit info`` section)."""

    library: Library
    name: str

    @property
    def catalog(self) -> Any:
        read = _declaration(self.name).read_catalog
        if read is None:
            raise BadArgument(f"the {self.name} domain declares no catalog reader")
        return read(self.library.folder)

    def summary(self) -> dict:
        summarise = _declaration(self.name).summarise
        return {} if summarise is None else summarise(self.library.folder)


def _declaration(name: str) -> Any:
    from . import domains

    return domains.get(name)


class Library:
    """An assetkit library opened for use (see :func:`open_library`).

    ``folder``: its :class:`assetkit.library.Library` (paths and policies); ``root``: its
    folder; ``is_default``: whether it is the embedded default library (read-only for content).
    Domain accessors: :attr:`poses`, :attr:`textures`, :attr:`clothing`, :attr:`identity`, any
    other registered domain as an attribute of its name, and :meth:`domain`; each a
    :class:`DomainView`.
    """

    def __init__(self, folder: LibraryFolder):
        self.folder = folder

    @property
    def is_default(self) -> bool:
        return self.folder.embedded

    def __repr__(self) -> str:
        return f"assetkit.Library({str(self.root)!r}{', default' if self.is_default else ''})"

    @property
    def root(self) -> Path:
        return self.folder.root

    def content_hash(self) -> str:
        """``sha256:`` of the library's content (what every table records)."""
        return self.folder.content_hash()

    # --- reading --------------------------------------------------------------------------
    def domains(self) -> list[str]:
        """Names of the registered domains (:mod:`assetkit.domains`), in registry order."""
        from . import domains

        return list(domains.names())

    def domain(self, name: str) -> DomainView:
        """The :class:`DomainView` of domain ``name`` (:class:`BadArgument` naming the known ones)."""
        _declaration(name)
        return DomainView(self, name)

    def __getattr__(self, name: str) -> DomainView:
        # A domain registered later (environments, hair, ...) is reachable as lib.<name> too.
        if name.startswith("_") or name not in self.domains():
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return DomainView(self, name)

    @property
    def poses(self) -> DomainView:
        return self.domain("poses")

    @property
    def textures(self) -> DomainView:
        return self.domain("textures")

    @property
    def clothing(self) -> DomainView:
        return self.domain("clothing")

    @property
    def identity(self) -> DomainView:
        return self.domain("identity")

    def info(self) -> dict:
        """JSON-ready summary: content hash and one section per domain (``assetkit info --json``)."""
        from .info import library_info

        return library_info(self.folder)

    # --- writing: the library folder's lock enforces the policies (see the module docstring) ---
    def ingest(
        self,
        sources: Sequence[PathLike],
        *,
        fps: float = 30.0,
        dataset: str | None = None,
        source_fps: float | None = None,
        max_frames: int | None = None,
        face_mask: PathLike | None = None,
        body_mask: PathLike | None = None,
        lock_timeout: float | None = 60.0,
        workers: int = 2,
        progress: ProgressSink = NULL_PROGRESS,
        client: Any = None,
    ) -> IngestReport:
        """Ingest source files and folders (``assetkit ingest``); bad files are rejected one by
        one in the report, never raised. Raises for the default library or a held lock."""
        from .budgets import DEFAULT_MAX_FRAMES
        from .ingest import IngestOptions, ingest

        options = IngestOptions(
            fps=fps,
            dataset=dataset,
            source_fps=source_fps,
            max_frames=DEFAULT_MAX_FRAMES if max_frames is None else max_frames,
            lock_timeout=lock_timeout,
            workers=workers,
            face_mask=None if face_mask is None else Path(face_mask),
            body_mask=None if body_mask is None else Path(body_mask),
        )
        options.client = client  # a distributed.Client reads the sources on a cluster (assetkit.cluster)
        return ingest(self.folder, [Path(s) for s in sources], options, progress)

    def fit_body(
        self,
        male: PathLike | None = None,
        female: PathLike | None = None,
        neutral: PathLike | None = None,
        *,
        samples: int = 1000,
        seed: int = 0,
        lock_timeout: float | None = 60.0,
    ) -> Any:
        """Fit and store the gendered -> neutral body-shape transfer (``assetkit identity fit-body``)."""
        from .identity.fits import fit_body_into

        files: dict[str, str | Path | None] = {
            g: None if p is None else Path(p) for g, p in (("male", male), ("female", female), ("neutral", neutral))
        }
        return fit_body_into(self.folder, files, samples=samples, seed=seed, lock_timeout=lock_timeout)

    def fit_face(
        self, table: PathLike | None = None, *, shrinkage: str = "auto", lock_timeout: float | None = 60.0
    ) -> Any:
        """Fit and store the face identity Gaussians (``assetkit identity fit-face``)."""
        from .identity.fits import fit_face_into

        return fit_face_into(self.folder, table, shrinkage=shrinkage, lock_timeout=lock_timeout)

    def classify_poses(
        self,
        *,
        components: int = 8,
        seed: int = 0,
        subsample: int = 200_000,
        tpose_threshold: float | None = None,
        lock_timeout: float | None = 60.0,
        progress: ProgressSink = NULL_PROGRESS,
    ) -> Any:
        """Fit and store the pose classes (derived data, allowed in the default library);
        ``tpose_threshold`` (radians) None: the default of :mod:`assetkit.poses.tpose`."""
        from .poses.classify import fit_classes
        from .poses.tpose import DEFAULT_TPOSE_THRESHOLD

        threshold = DEFAULT_TPOSE_THRESHOLD if tpose_threshold is None else tpose_threshold
        with self.folder.lock(lock_timeout, derived=True):
            return fit_classes(
                self.folder,
                components=components,
                seed=seed,
                subsample=subsample,
                tpose_threshold=threshold,
                progress=progress,
            )

    # --- checking ---------------------------------------------------------------------------
    def qa(
        self,
        rules: Sequence[str] | None = None,
        skip: Sequence[str] | None = None,
        *,
        fit_classes: bool = True,
        rehash: bool = False,
        use_check_cache: bool = True,
        html: PathLike | None = None,
        json: PathLike | None = None,
        progress: ProgressSink = NULL_PROGRESS,
        client: Any = None,
    ) -> QAReport:
        """Run the QA rules (ids or groups; ``None`` = all) and return the report; ``html`` /
        ``json`` also write it there; ``rehash`` ignores the stat-keyed hash cache and the
        check-result cache (``data/qa/check-cache.json``) and rewrites both;
        ``use_check_cache=False`` re-runs every content check without that cache. Findings
        never raise: inspect ``report.findings``."""
        from .qa.report_html import write_html_report
        from .qa.report_json import write_json_report
        from .qa.rules import select_rules
        from .qa.run import run_qa

        rules_l, skip_l = (None if r is None else list(r) for r in (rules, skip))
        select_rules(rules_l, skip_l)  # unknown names fail before any work
        report = run_qa(
            self.folder,
            rules_l,
            skip_l,
            progress=progress,
            fit_classes=fit_classes,
            rehash=rehash,
            client=client,
            use_check_cache=use_check_cache,
        )
        if html is not None:
            write_html_report(report, html)
        if json is not None:
            write_json_report(report, json)
        return report

    # --- textures ------------------------------------------------------------------------
    def match_skin(self, face_id: str, *, max_delta: float | None = None, metric: str = "redmean") -> Any:
        """Body textures within ``max_delta`` of a face texture's skin tone, nearest first."""
        from .textures.index import load_index
        from .textures.match import match_skin

        return match_skin(load_index(self.folder), face_id, max_delta, metric)

    def bake_skin(self, face_id: str, body_id: str, out: PathLike) -> Any:
        """Write the body albedo colour-transferred to the face's skin tone (``assetkit bake-skin``)."""
        from .textures.bake import bake_skin

        return bake_skin(self.folder, face_id, body_id, out)

    def transfer_betas(self, gender: str, betas: Sequence[float]) -> list[float]:
        """Gendered betas -> neutral betas with the library's body transfer fit."""
        from .identity.fits import to_neutral_betas

        return [float(x) for x in to_neutral_betas(self.folder, gender, betas)]

    # --- samplers: a pyarrow.Table without ``out``, else the writer's result ----------------
    def sample_poses(
        self,
        n: int = 100_000,
        seed: int = 0,
        *,
        out: PathLike | None = None,
        fmt: str | None = None,
        progress: ProgressSink = NULL_PROGRESS,
        client: Any = None,
        shards: int | None = None,
        shard_index: int | None = None,
        **options: Any,
    ) -> Any:
        """The pose table (``assetkit sample-poses``). ``options``: the fields of
        :class:`assetkit.poses.sample.PoseSampleParams` (``tpose_weight``, ``mirror_prob``, ...);
        ``client``: a ``distributed.Client`` to draw the chunks on (:mod:`assetkit.cluster`).
        ``shards``: write ``out`` as a folder of that many Parquet shards and ``manifest.json``
        (``shard_index``: shard ``I`` alone, merged later by :func:`merge_manifest`)."""
        from .poses.sample import PoseSampleParams, sample_poses

        params = _make(PoseSampleParams, "sample_poses", n=n, seed=seed, **options)
        if shards is not None or shard_index is not None:
            from .poses.shards import write_pose_shards

            if out is None:
                raise BadArgument("shards are written to a folder: give out=")
            if fmt not in (None, "parquet"):
                raise BadArgument(f"shards are Parquet files; --format {fmt} writes one table, without --shards")
            if shards is None:
                raise BadArgument("--shard-index needs --shards")
            return write_pose_shards(
                self.folder, params, out, shards, shard_index=shard_index, progress=progress, client=client
            )
        result = sample_poses(self.folder, params, out, fmt, progress=progress, client=client)
        return result.table if out is None else result

    def sample_textures(
        self,
        n: int = 100_000,
        seed: int = 0,
        *,
        out: PathLike | None = None,
        fmt: str | None = None,
        max_delta: float | None = None,
        metric: str = "redmean",
        stratify: str | None = None,
    ) -> Any:
        """Face/body texture pairs with their colour adjustment (``assetkit sample-textures``);
        with ``out`` the summary dict (``path``, ``rows``, ``within_bound``, ...)."""
        from .textures.sample import write_samples

        if stratify not in (None, "none", "monk"):
            raise BadArgument(f"stratify must be none or monk, got {stratify!r}")
        result = write_samples(
            self.folder,
            out,
            n=n,
            seed=seed,
            max_delta=max_delta,
            metric=metric,
            stratify=None if stratify in (None, "none") else stratify,
            fmt=fmt,
        )
        return result.pop("table") if out is None else result

    def sample_clothing(
        self,
        n: int | None = None,
        seed: int = 0,
        *,
        out: PathLike | None = None,
        fmt: str | None = None,
        probabilities: dict[str, float] | None = None,
        config: PathLike | None = None,
        gender: str | None = None,
        identities: PathLike | None = None,
    ) -> Any:
        """Outfits (``assetkit sample-clothing``): ``n`` rows (default 100,000, or one per row of
        the ``identities`` table); ``probabilities`` override ``config``'s (a JSON/TOML file)."""
        from .clothing.outfits import OutfitConfig, write_outfit_table

        if n is not None and n < 0:
            raise BadArgument(f"--n must be >= 0, got {n}")
        if n is None and identities is None:
            n = 100_000
        cfg = OutfitConfig.from_file(config) if config is not None else OutfitConfig()
        if probabilities:
            cfg = cfg.with_overrides(probabilities)
        result = write_outfit_table(self.folder, n, seed, out, cfg, gender=gender, fmt=fmt, identities=identities)
        return result.table if out is None else result

    def sample_identities(
        self,
        n: int,
        seed: int = 0,
        *,
        out: PathLike | None = None,
        fmt: str | None = None,
        gender_mix: str | Sequence[float] = (1, 1, 1),
        body_sd: float = 1.0,
        progress: ProgressSink = NULL_PROGRESS,
    ) -> Any:
        """Identities: gender, neutral body betas and a face identity per row (``assetkit sample-identities``)."""
        from .identity.sample import write_identities

        result = write_identities(
            self.folder, out, n, seed=seed, gender_mix=gender_mix, body_sd=body_sd, fmt=fmt, progress=progress
        )
        return result.table if out is None else result

    def recipes(self, n: int = 100_000, seed: int = 0, **options: Any) -> Recipes:
        """Render recipes of this library (``assetkit sample``): a :class:`Recipes`; ``options``
        are the fields of :class:`assetkit.recipes.params.RecipeParams`, with ``pose`` a dict
        (or :class:`~assetkit.poses.sample.PoseSampleParams`) of pose-sampler options."""
        from .poses.sample import PoseSampleParams
        from .recipes.params import RecipeParams

        pose = options.pop("pose", None)
        if isinstance(pose, dict):
            pose = _make(PoseSampleParams, "pose", **pose)
        if "gender_mix" in options and isinstance(options["gender_mix"], str):
            from .identity.sample import parse_mix

            options["gender_mix"] = tuple(float(x) for x in parse_mix(options["gender_mix"]))
        params = _make(RecipeParams, "recipes", n=n, seed=seed, **options, **({} if pose is None else {"pose": pose}))
        return Recipes(self, params)

    def sample_recipes(
        self,
        n: int = 100_000,
        seed: int = 0,
        *,
        out: PathLike | None = None,
        usd: bool = False,
        progress: ProgressSink = NULL_PROGRESS,
        client: Any = None,
        shard_index: int | None = None,
        processes: int | str = 1,
        **options: Any,
    ) -> Any:
        """Render recipes: a ``pyarrow.Table`` of all rows without ``out``, else the shards and
        ``manifest.json`` written to the folder ``out`` (a :class:`RecipeResult`); ``client`` (a
        ``distributed.Client``) writes the shards on a cluster, ``shard_index`` only that shard;
        ``processes``: local processes writing shards at once (1, the default: this one;
        ``"auto"``: one per core for shards of 250,000 rows or more; see
        :func:`assetkit.recipes.shards.write_recipes`)."""
        recipes = self.recipes(n, seed, **options)
        if out is None:
            if usd or shard_index is not None or processes != 1:
                raise BadArgument("usd / shard_index / processes write shards: give out= (a folder)")
            return recipes.table(progress=progress)
        return recipes.write(
            out, usd=usd, progress=progress, client=client, shard_index=shard_index, processes=processes
        )


def _make(cls: type, what: str, **kwargs: Any) -> Any:
    """``cls(**kwargs)``, an unknown keyword reported as :class:`BadArgument` listing the known ones."""
    from dataclasses import fields

    known = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise BadArgument(f"{what}: unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return cls(**kwargs)


class Recipes:
    """Render recipes of one library with fixed parameters: any row range can be computed
    alone (each row's randomness is counter-based), so :meth:`rows` regenerates exactly the
    rows a full run wrote, and :meth:`from_manifest` reloads a run from its ``manifest.json``.
    """

    def __init__(self, library: Library, params: RecipeParams):
        params.validate()
        self.library, self.params = library, params
        self._sampler: Any = None

    @classmethod
    def from_manifest(cls, path: PathLike, library: Library | PathLike | None = None) -> Recipes:
        """The recipes a folder (or its ``manifest.json``) was written with. ``library``: the
        library they were sampled from (default: the embedded default library); raises
        :class:`LibraryError` when its content hash differs from the manifest's, since the
        regenerated rows would then differ from the stored ones."""
        from .recipes.params import RecipeParams
        from .recipes.shards import MANIFEST, read_manifest

        folder = Path(path)
        if folder.name == MANIFEST and folder.is_file():
            folder = folder.parent
        manifest = read_manifest(folder)
        lib = library if isinstance(library, Library) else open_library(library)
        if lib.content_hash() != manifest.get("library_content_hash"):
            raise LibraryError(
                f"the recipes were sampled from a library with content hash {manifest.get('library_content_hash')}; "
                f"{lib.root} has {lib.content_hash()}, so regenerated rows would differ",
                path=folder / MANIFEST,
            )
        return cls(lib, RecipeParams.from_dict(manifest["parameters"]))

    @property
    def sampler(self) -> Any:
        """The loaded :class:`assetkit.recipes.compose.RecipeSampler` (built on first use)."""
        if self._sampler is None:
            from .recipes.compose import RecipeSampler

            self._sampler = RecipeSampler(self.library.folder, self.params)
        return self._sampler

    def rows(self, start: int, stop: int) -> pa.Table:
        """Rows ``[start, stop)`` as a ``pyarrow.Table`` (the columns a shard holds)."""
        return self.sampler.rows(start, stop)

    def table(self, progress: ProgressSink = NULL_PROGRESS) -> pa.Table:
        """All ``n`` rows in one ``pyarrow.Table``, provenance in its schema metadata."""
        from .recipes.shards import recipes_table

        return recipes_table(self.library.folder, self.params, self.sampler, progress)

    def write(
        self,
        out: PathLike,
        *,
        usd: bool = False,
        progress: ProgressSink = NULL_PROGRESS,
        client: Any = None,
        shard_index: int | None = None,
        processes: int | str = 1,
    ) -> RecipeResult:
        """Write the shards and ``manifest.json`` into the folder ``out`` (see :meth:`Library.sample_recipes`)."""
        from .recipes.shards import write_recipes

        return write_recipes(
            self.library.folder,
            self.params,
            out,
            usd=usd,
            progress=progress,
            client=client,
            shard_index=shard_index,
            processes=processes,
        )


def open_library(path: PathLike | None = None, *, create: bool = False) -> Library:
    """Open the library at ``path``; ``None`` opens the embedded default library (built and
    cached on first use, see :mod:`assetkit.default_library`). With ``create=True`` a new or
    empty folder is accepted (:meth:`Library.ingest` creates the library in it), a non-empty
    folder that is no library is refused; without it a missing or foreign folder raises
    :class:`~assetkit.errors.LibraryError`."""
    if path is None:
        from .default_library import default_library

        return Library(default_library())
    folder = LibraryFolder(Path(path).expanduser().absolute())
    if create:
        folder.refuse_foreign_folder()  # a non-empty folder that is no library must not get catalogs/
    else:
        folder.require()
    return Library(folder)


def export_pose(
    table: PathLike, row: int, fmt: str = "smpl", out: PathLike | None = None, *, eyes: bool = False
) -> Any:
    """Write one row of a pose or recipe table as a ``.smpl`` file or a UsdSkel animation."""
    from .interchange import export_pose as _export

    return _export(table, row, fmt, out, eyes=eyes)


def bundle(
    recipes: PathLike,
    out: PathLike,
    *,
    library: Library | PathLike | None = None,
    copy: bool = False,
    progress: ProgressSink = NULL_PROGRESS,
) -> Any:
    """Gather a recipe folder and exactly the library files it references into ``out``, a
    folder that opens anywhere (``assetkit bundle``; layout in ``docs/bundles.md``). ``library``:
    default the manifest's ``asset_root``; files are hard-linked unless ``copy``."""
    from .recipes.bundle import make_bundle

    lib = library.folder if isinstance(library, Library) else None if library is None else open_library(library).folder
    return make_bundle(recipes, out, library=lib, link=not copy, progress=progress)


def verify(bundle_dir: PathLike, progress: ProgressSink = NULL_PROGRESS) -> Any:
    """Recheck every file of a bundle against its ``bundle.json`` (``assetkit verify``)."""
    from .recipes.bundle import verify_bundle

    return verify_bundle(bundle_dir, progress)


def merge_manifest(folder: PathLike) -> ShardsResult:
    """Assemble ``manifest.json`` of a sharded folder — recipes (``sample_recipes(shard_index=...)``)
    or pose shards (``sample_poses(shards=K, shard_index=...)``) — from its shard manifests
    (``assetkit merge-manifest``): a ``RecipeResult`` or ``PoseShardsResult``."""
    from .sharding import merge_manifest as _merge

    return _merge(folder)
