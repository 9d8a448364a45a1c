"""``sample-poses``: the pose table a renderer turns into images, one row per image.

Pipeline per chunk of rows (all numpy over whole chunks; no per-sample Python):

1. draw frames from the weights ``w = c * m**p`` (:mod:`.weights`) of the current pose classes
   (:mod:`.classify`, refitted automatically when the pose catalog changed);
2. gather their pose, jaw, translation from the frame store;
3. splice MANO hands where the sequence has none captured (and, with ``hand_splice_prob``,
   over captured ones too) (:mod:`.hands`);
4. draw an expression frame independently; its eye pose and jaw replace the sequence's when
   the expression library has them (:mod:`.expressions`);
5. mirror the whole row with ``mirror_prob`` (:mod:`.mirror`), after splicing.

Values in the table are final: a renderer applies them as they are. Each decision draws from
its own stream of ``SeedSequence(seed).spawn(...)`` so that the table is a pure function of
(library, parameters, seed), and rows are produced in fixed-size chunks, so ``n = 10**7``
streams to disk in bounded memory.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..arrow_arrays import fixed_float32, from_numpy, strings, take
from ..errors import AssetkitWarning, BadArgument
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..schema import TABLE_SCHEMA_VERSIONS
from ..tables import BackgroundWrites, TableWriter, format_from_path, table_metadata
from . import layout as L
from .catalog import read_catalog
from .classify import DEFAULT_COMPONENTS, DEFAULT_SUBSAMPLE, ensure_classes, load_classes
from .expressions import expression_probabilities, load_expression_bank
from .frames import FrameIndex
from .hands import load_hand_banks, splice_hands
from .mirror import mirror_rows
from .npy_rows import rows_of
from .tpose import DEFAULT_TPOSE_THRESHOLD, check_tpose_threshold, describe_tpose
from .weights import BALANCE_METHODS, sampling_cdf

CHUNK_ROWS = 1 << 16  # fixed: output bytes must not depend on memory or machine
MAX_ROWS = 10**9


def check_rows_and_seed(n, seed) -> None:
    """``--n`` a positive integer up to :data:`MAX_ROWS`; ``--seed`` a non-negative integer."""
    if not isinstance(n, int | np.integer) or n <= 0:
        raise BadArgument(f"--n must be a positive integer, got {n}")
    if n > MAX_ROWS:
        raise BadArgument(f"--n must be at most {MAX_ROWS:,}, got {n:,}")
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise BadArgument(f"--seed must be a non-negative integer, got {seed}")


@dataclass
class PoseSampleParams:
    """Parameters of ``sample-poses`` (all recorded in the table's metadata)."""

    n: int = 100_000
    seed: int = 0
    tpose_weight: float = 0.05
    interest_power: float = 1.0
    balance: str = "none"
    mirror_prob: float = 0.5
    hand_splice_prob: float = 0.0
    expression_power: float = 1.0
    components: int = DEFAULT_COMPONENTS
    classify_seed: int = 0
    classify_subsample: int = DEFAULT_SUBSAMPLE
    tpose_threshold: float = DEFAULT_TPOSE_THRESHOLD

    def validate(self) -> None:
        check_rows_and_seed(self.n, self.seed)
        check_tpose_threshold(self.tpose_threshold)
        for name in ("mirror_prob", "hand_splice_prob"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 <= v <= 1.0):
                raise BadArgument(f"--{name.replace('_', '-')} must be a probability in [0, 1], got {v}")
        if self.balance not in BALANCE_METHODS:
            raise BadArgument(f"--balance must be one of {', '.join(BALANCE_METHODS)}, got {self.balance!r}")
        if not (np.isfinite(self.tpose_weight) and self.tpose_weight >= 0):
            raise BadArgument(f"--tpose-weight must be >= 0, got {self.tpose_weight}")
        if not (np.isfinite(self.expression_power) and self.expression_power >= 0):
            raise BadArgument(f"--expression-power must be >= 0, got {self.expression_power}")
        if not np.isfinite(self.interest_power):
            raise BadArgument(f"--interest-power must be finite, got {self.interest_power}")
        if not isinstance(self.classify_seed, int | np.integer) or not 0 <= self.classify_seed < 2**32:
            raise BadArgument(f"--classify-seed must be an integer in [0, 2**32), got {self.classify_seed}")
        if not isinstance(self.classify_subsample, int | np.integer) or self.classify_subsample < 10 * self.components:
            raise BadArgument(
                f"--classify-subsample must be at least 10 x --components "
                f"({10 * self.components}), got {self.classify_subsample}"
            )


@dataclass
class PoseSampleResult:
    """What :func:`sample_poses` made: ``path`` (None for an in-memory table, then in ``table``),
    row count, the weight summary and the per-class / per-dataset counts."""

    path: Path | None
    rows: int
    weight_summary: dict
    class_counts_frames: dict[str, int]
    class_counts_samples: dict[str, int]
    dataset_counts_samples: dict[str, int]
    tpose_classes: list[int]
    refitted: bool
    warnings: list[str] = field(default_factory=list)
    table: Any = field(default=None, repr=False, compare=False)  # pyarrow.Table when path is None

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k != "table"}
        d["path"] = None if self.path is None else str(self.path)
        return d


def pose_table_schema(n_expr: int):
    """The Arrow schema of the pose table (column names are a contract: add, never rename)."""
    import pyarrow as pa

    def vec(n: int):
        return pa.list_(pa.float32(), n)

    return pa.schema(
        [
            ("sample_id", pa.int64()),
            ("dataset", pa.string()),
            ("sequence_id", pa.string()),
            ("source_file", pa.string()),
            ("subject", pa.string()),
            ("gender", pa.string()),
            ("frame", pa.int64()),
            ("source_frame", pa.int64()),
            ("time", pa.float64()),
            ("pose_class", pa.int32()),
            ("is_tpose", pa.bool_()),
            ("tpose_prob", pa.float32()),
            ("weight", pa.float64()),
            ("mirrored", pa.bool_()),
            ("root_orient", vec(3)),
            ("body_pose", vec(63)),
            ("left_hand_pose", vec(45)),
            ("right_hand_pose", vec(45)),
            ("eye_pose", vec(6)),
            ("jaw_pose", vec(3)),
            ("trans", vec(3)),
            ("left_hand_source", pa.string()),
            ("right_hand_source", pa.string()),
            # Arrow has no zero-width fixed list: without an expression library both are null.
            ("expression_id", pa.string()),
            ("expression", vec(n_expr) if n_expr else pa.list_(pa.float32())),
        ]
    )


def hand_source_labels(origin: str, rows: int):
    """``captured`` then ``mano:<origin>:<row>`` for each of a hand bank's ``rows``: a row's
    hand source is entry ``bank row + 1`` (``-1``, kept, is ``captured``)."""
    return strings(["captured", *(f"mano:{origin}:{k}" for k in range(rows))])


# Columns of the uniform matrix a draw consumes, one decision each.
U_FRAME, U_MIRROR, U_SPLICE, U_LEFT, U_RIGHT, U_EXPR = range(6)
N_UNIFORMS = 6


class PoseSampler:
    """Everything a pose draw needs, loaded once: frame weights, pose classes, hand and
    expression banks. :meth:`draw` turns an (n, 6) matrix of uniforms into n final pose rows,
    so callers choose where the randomness comes from (streams for ``sample-poses``,
    counter-based per-row uniforms for render recipes)."""

    def __init__(self, library: Library, params: PoseSampleParams, progress: ProgressSink = NULL_PROGRESS):
        params.validate()
        self.library, self.params = library, params
        self.notes: list[str] = []
        catalog = read_catalog(library)
        self.index = index = FrameIndex.open(library, catalog)
        self.classes, self.refitted = ensure_classes(
            library,
            components=params.components,
            seed=params.classify_seed,
            subsample=params.classify_subsample,
            tpose_threshold=params.tpose_threshold,
            progress=progress,
        )
        if self.refitted:  # the fit's in-memory arrays, swapped for the files it wrote
            stored = load_classes(library)
            if stored is not None and stored.meta == self.classes.meta:
                self.classes = stored
        if not self.classes.tpose_classes:
            self.notes.append(describe_tpose(self.classes.meta))
        seqs = index.sequences
        self.datasets = sorted({e.dataset for e in seqs})
        self.dataset_of_seq = np.array([self.datasets.index(e.dataset) for e in seqs], dtype=np.int64)
        # Per-frame class columns are read where they are stored, a block or the drawn rows
        # at a time: the sampler holds one per-frame array, the CDF (8 bytes a frame).
        self.class_rows = {name: rows_of(getattr(self.classes, name)) for name in ("klass", "tpose_prob", "interest")}

        def dataset_codes(lo: int, hi: int) -> np.ndarray:
            return self.dataset_of_seq[index.sequence_of(np.arange(lo, hi))]

        self.weights, self.cdf, self.summary = sampling_cdf(
            index.n_frames,
            self.class_rows["tpose_prob"].read,
            self.class_rows["interest"].read,
            dataset_codes,
            tpose_weight=params.tpose_weight,
            interest_power=params.interest_power,
            balance=params.balance,
            datasets=len(self.datasets),
        )
        self.left_bank, self.right_bank = load_hand_banks(library, catalog)
        self.cap_l = np.array([e.left_hand_captured for e in seqs])
        self.cap_r = np.array([e.right_hand_captured for e in seqs])
        if self.left_bank is None and (params.hand_splice_prob > 0 or not (self.cap_l.all() and self.cap_r.all())):
            self.notes.append(
                "no hand library in the catalog: hands are not spliced and every row keeps its "
                "sequence's own hand pose; ingest MANO ___L.npy/___R.npy files to splice hands"
            )
        self.bank = load_expression_bank(library, catalog)
        if self.bank is None:
            self.notes.append(
                "no expression library in the catalog: expression columns are empty and eyes come from the sequences"
            )
            self.n_expr = 0
        else:
            self.n_expr = len(self.bank.names)
            self.ecdf = np.cumsum(expression_probabilities(self.bank.activation, params.expression_power))
            self.ecdf /= self.ecdf[-1]
        self._strings: dict[str, Any] | None = None
        self._hand_labels: tuple[Any, Any] = (None, None)
        self._schemas: dict[str, Any] = {}  # by prefix: built once, not per chunk

    def schema(self, prefix: str = ""):
        if prefix not in self._schemas:
            import pyarrow as pa

            s = pose_table_schema(self.n_expr)
            self._schemas[prefix] = pa.schema([pa.field(prefix + f.name, f.type) for f in s])
        return self._schemas[prefix]

    def draw(self, u: np.ndarray) -> dict:
        """Pose rows for uniforms ``u`` (n, 6) (columns ``U_*``): a dict of numpy arrays."""
        params, index = self.params, self.index
        c = u.shape[0]
        # Searched in ascending order (the same index for every key; sorted keys walk the CDF
        # forwards instead of missing the cache at random), and that order is the frames' too.
        order = np.argsort(u[:, U_FRAME], kind="stable")
        frames = np.empty(c, dtype=np.int64)
        frames[order] = np.searchsorted(self.cdf, u[order, U_FRAME], side="right")
        np.minimum(frames, index.n_frames - 1, out=frames)
        plan = index.plan(frames)  # one row mapping for the five columns gathered below
        seq = plan.seq
        pose = index.gather("pose", frames, plan)
        jaw = index.gather("jaw", frames, plan)
        trans = index.gather("trans", frames, plan)
        force = u[:, U_SPLICE] < params.hand_splice_prob
        rows_l = rows_r = np.full(c, -1, dtype=np.int64)
        if self.left_bank is not None and self.right_bank is not None:  # loaded as a pair
            # in place, into views of the gathered rows (ours): no copies of the hand columns
            _, rows_l = splice_hands(
                pose[:, L.LEFT_HAND], ~self.cap_l[seq] | force, self.left_bank, u[:, U_LEFT], in_place=True
            )
            _, rows_r = splice_hands(
                pose[:, L.RIGHT_HAND], ~self.cap_r[seq] | force, self.right_bank, u[:, U_RIGHT], in_place=True
            )
        mirrored = u[:, U_MIRROR] < params.mirror_prob
        pose, jaw, trans = mirror_rows(pose, jaw, trans, mirrored, in_place=True)  # gathered copies, ours
        erows = None
        if self.bank is not None:
            # After the mirror: the expression is drawn independently of the body, so its eyes
            # and jaw stay as captured, consistent with its (unmirrored) blendshape weights.
            erows = np.searchsorted(self.ecdf, u[:, U_EXPR], side="right")
            np.minimum(erows, self.bank.weights.shape[0] - 1, out=erows)
            has_eye = self.bank.has_eye[erows]
            pose[has_eye, L.EYES] = self.bank.eye_pose[erows[has_eye]]
            has_jaw = self.bank.has_jaw[erows]
            jaw[has_jaw] = self.bank.jaw[erows[has_jaw]]
        return {
            "frames": frames,
            "seq": seq,
            "pose": pose,
            "jaw": jaw,
            "trans": trans,
            "mirrored": mirrored,
            "rows_l": rows_l,
            "rows_r": rows_r,
            "erows": erows,
            "source_frame": index.gather("source_frame", frames, plan).astype(np.int64),
            "time": index.gather("time", frames, plan),
            **self._frame_classes(frames, order, seq),
        }

    def _frame_classes(self, frames: np.ndarray, order: np.ndarray, seq: np.ndarray) -> dict:
        """Class, T-pose probability and sampling probability of drawn ``frames`` (n,);
        ``frames[order]`` is ascending."""
        ascending = frames[order]
        got = {
            name: rows.take(ascending, where=order, out=np.empty(frames.size, rows.dtype))
            for name, rows in self.class_rows.items()
        }
        codes = self.dataset_of_seq[seq] if self.weights.scale is not None else None
        return {
            "klass": got["klass"],
            "tpose_prob": got["tpose_prob"],
            "weight": self.weights.probabilities(got["tpose_prob"], got["interest"], codes),
        }

    def columns(self, d: dict, sample_ids: np.ndarray, prefix: str = "") -> dict:
        """Arrow columns of :func:`pose_table_schema` for a draw, names prefixed with ``prefix``."""
        import pyarrow as pa

        # Arrays from their buffers, strings by taking from per-sequence / per-bank-row labels:
        # pa.array, pa.scalar and pc.cast would import pandas (arrow_arrays).
        if self._strings is None:
            seqs = self.index.sequences
            lb, rb = self.left_bank, self.right_bank
            # labels first, _strings last: a thread seeing _strings set finds both (render
            # recipes compose row ranges on several threads)
            self._hand_labels = (
                hand_source_labels(lb.origin if lb else "L", lb.poses.shape[0] if lb else 0),
                hand_source_labels(rb.origin if rb else "R", rb.poses.shape[0] if rb else 0),
            )
            self._strings = {
                k: strings([getattr(e, k) for e in seqs])
                for k in ("dataset", "sequence_id", "source_file", "subject", "gender")
            }
        pose, klass, frames = d["pose"], d["klass"], d["frames"]
        seq_arr = from_numpy(np.asarray(d["seq"], dtype=np.int64))
        cols = {"sample_id": from_numpy(np.asarray(sample_ids, dtype=np.int64))}
        for k, arr in self._strings.items():
            cols[k] = take(arr, seq_arr)
        cols.update(
            {
                "frame": from_numpy(frames - self.index.offsets[d["seq"]]),
                "source_frame": from_numpy(d["source_frame"]),
                "time": from_numpy(d["time"]),
                "pose_class": from_numpy(klass.astype(np.int32)),
                "is_tpose": from_numpy(d["tpose_prob"] >= 0.5),  # as PoseClasses.is_tpose
                "tpose_prob": from_numpy(d["tpose_prob"]),
                "weight": from_numpy(d["weight"]),
                "mirrored": from_numpy(d["mirrored"]),
                "root_orient": fixed_float32(pose[:, L.ROOT], 3),
                "body_pose": fixed_float32(pose[:, L.BODY], 63),
                "left_hand_pose": fixed_float32(pose[:, L.LEFT_HAND], 45),
                "right_hand_pose": fixed_float32(pose[:, L.RIGHT_HAND], 45),
                "eye_pose": fixed_float32(pose[:, L.EYES], 6),
                "jaw_pose": fixed_float32(d["jaw"], 3),
                "trans": fixed_float32(d["trans"], 3),
                "left_hand_source": take(self._hand_labels[0], d["rows_l"] + 1),
                "right_hand_source": take(self._hand_labels[1], d["rows_r"] + 1),
            }
        )
        n = frames.size
        if self.bank is not None:
            cols["expression_id"] = self.bank.ids(d["erows"])
            cols["expression"] = fixed_float32(self.bank.weights[d["erows"]], self.n_expr)
        else:
            # Absent, so null (as every table marks an absent value), not "" and [].
            cols["expression_id"] = pa.nulls(n, pa.string())
            cols["expression"] = pa.nulls(n, pa.list_(pa.float32()))
        return {prefix + k: v for k, v in cols.items()}

    def metadata(self) -> dict:
        """What a table built from this sampler records about it."""
        lb, rb, bank, classes = self.left_bank, self.right_bank, self.bank, self.classes
        return {
            "joint_layout": {
                "root_orient": "joint 0 (pelvis)",
                "body_pose": "joints 1..21, SMPL-H order",
                "left_hand_pose": "15 MANO joints",
                "right_hand_pose": "15 MANO joints",
                "eye_pose": "left eye, right eye",
                "units": "axis-angle radians; trans metres",
            },
            "expression_names": bank.names if bank is not None else [],
            "pose_classes": {
                "components": self.params.components,
                "tpose_classes": classes.tpose_classes,
                "tpose_threshold": classes.meta["tpose_threshold"],
                "tpose_components": classes.meta["tpose_components"],
                "rest_distance": classes.meta["rest_distance"],
                "fit_seed": classes.meta["seed"],
                "fit_subsample": classes.meta["subsample"],
                "poses_content_hash": classes.meta["poses_content_hash"],
                "counts_frames": classes.counts(),
            },
            "weights": self.summary.to_dict(),
            "hand_banks": {
                "left": None if lb is None else [lb.origin, int(lb.poses.shape[0])],
                "right": None if rb is None else [rb.origin, int(rb.poses.shape[0])],
            },
            "stored_fps": sorted({e.stored_fps for e in self.index.sequences}),
            "warnings": self.notes,
        }


def _streams(seed: int, start: int) -> list[np.random.Generator]:
    """One independent stream per decision (so the table does not depend on the chunk size),
    each advanced to row ``start``: a float64 draw consumes one 64-bit output of PCG64, so chunk
    ``[start, start + c)`` reads the same numbers whether earlier chunks were drawn here or not."""
    out = []
    for s in np.random.SeedSequence(seed).spawn(N_UNIFORMS):
        bits = np.random.PCG64(s)
        bits.advance(start)
        out.append(np.random.Generator(bits))
    return out


def _chunk(sampler: PoseSampler, params: PoseSampleParams, start: int, c: int):
    """Rows ``[start, start + c)`` as a table, with the chunk's per-class and per-dataset counts."""
    import pyarrow as pa

    u = np.column_stack([g.random(c) for g in _streams(params.seed, start)])
    d = sampler.draw(u)
    kc = np.bincount(d["klass"], minlength=params.components)
    dc = np.bincount(sampler.dataset_of_seq[d["seq"]], minlength=len(sampler.datasets))
    cols = sampler.columns(d, np.arange(start, start + c))
    return pa.Table.from_pydict(cols, schema=sampler.schema()), kc, dc


@dataclass(frozen=True)
class _ChunkJob:
    library_root: str
    embedded: bool
    params: PoseSampleParams
    start: int
    count: int
    staging: str


def _chunk_task(job: _ChunkJob) -> tuple[str, np.ndarray, np.ndarray]:
    """Cluster task: draw one chunk on a worker, write it as an Arrow file in the staging folder."""
    import pyarrow.ipc as ipc

    from ..atomic import atomic_path

    sampler = PoseSampler(Library(Path(job.library_root), embedded=job.embedded), job.params)
    table, kc, dc = _chunk(sampler, job.params, job.start, job.count)
    path = Path(job.staging) / f"chunk-{job.start:012d}.arrow"
    with atomic_path(path) as tmp, ipc.new_file(str(tmp), table.schema) as writer:
        writer.write_table(table)
    return str(path), kc, dc


def write_rows(
    sampler: PoseSampler,
    params: PoseSampleParams,
    writer: TableWriter,
    start: int,
    stop: int,
    task=None,
    client=None,
    staging_beside: Path | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Write rows ``[start, stop)`` through ``writer``, in chunks of :data:`CHUNK_ROWS` from
    ``start``; returns their (per-class, per-dataset) counts. ``client``: draw the chunks on a
    Dask cluster, staged as Arrow files in a temp folder beside ``staging_beside``."""
    class_counts = np.zeros(params.components, dtype=np.int64)
    ds_counts = np.zeros(len(sampler.datasets), dtype=np.int64)
    chunks = [(a, min(CHUNK_ROWS, stop - a)) for a in range(start, stop, CHUNK_ROWS)]
    if client is None:
        # Row groups are encoded and written on a background thread while the next chunk is
        # drawn (tables.BackgroundWrites: in order, at most one pending, the same bytes).
        with BackgroundWrites(writer) as background:
            for a, count in chunks:
                table, kc, dc = _chunk(sampler, params, a, count)
                class_counts += kc
                ds_counts += dc
                background.write(table)
                if task is not None:
                    task.advance(table.num_rows)
        return class_counts, ds_counts
    # Chunks drawn on the workers travel as Arrow files in a staging folder beside the
    # output, not through the scheduler; this process writes them in row order.
    import shutil

    import pyarrow.ipc as ipc

    from ..atomic import temp_folder
    from ..cluster import map_ordered

    if staging_beside is None:
        raise BadArgument("sampling on a Dask cluster stages its chunks beside the output: give --out")
    library = sampler.library
    staging = temp_folder(staging_beside)
    try:
        jobs = [_ChunkJob(str(library.root), library.embedded, params, a, count, str(staging)) for a, count in chunks]
        for path, kc, dc in map_ordered(client, _chunk_task, jobs):
            with ipc.open_file(path) as f:
                table = f.read_all()
            class_counts += kc
            ds_counts += dc
            writer.write(table)
            if task is not None:
                task.advance(table.num_rows)
            Path(path).unlink()
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return class_counts, ds_counts


def counts_by_name(sampler: PoseSampler, class_counts: np.ndarray, ds_counts: np.ndarray) -> tuple[dict, dict]:
    """Per-class ``{"0": n, ...}`` and per-dataset ``{name: n}`` row counts, as tables record them."""
    return (
        {str(k): int(v) for k, v in enumerate(class_counts)},
        {d: int(v) for d, v in zip(sampler.datasets, ds_counts, strict=True)},
    )


def pose_table_metadata(
    library_content_hash: str,
    sampler: PoseSampler,
    params: PoseSampleParams,
    per_class: dict,
    per_dataset: dict,
    **extra,
) -> dict:
    """The provenance a pose table (or shard) records: parameters, seed, library hash (hashed
    once per run by the caller), the sampler's metadata and the rows' counts (``extra``: more
    keys, e.g. a shard's place)."""
    return table_metadata(
        table="poses",
        schema_version=TABLE_SCHEMA_VERSIONS["poses"],
        parameters=asdict(params),
        seed=params.seed,
        library_content_hash=library_content_hash,
        extra={**sampler.metadata(), "counts_per_class": per_class, "counts_per_dataset": per_dataset, **extra},
    )


def sample_poses(
    library: Library,
    params: PoseSampleParams,
    out: str | Path | None,
    fmt: str | None = None,
    progress: ProgressSink = NULL_PROGRESS,
    client=None,
) -> PoseSampleResult:
    """Write the pose sampling table to ``out``; returns counts and the weight summary.
    With ``out=None`` nothing is written and the result's ``table`` holds the rows.

    ``client``: a ``distributed.Client`` (:mod:`assetkit.cluster`): each chunk of
    :data:`CHUNK_ROWS` rows is drawn on a worker; the table is the same bytes.
    (Shards, written together or one at a time: :mod:`assetkit.poses.shards`.)
    """
    params.validate()
    if out is not None:
        out = Path(out)
        if out.is_dir():
            raise BadArgument("--out is a folder; give a file name (e.g. poses.parquet)", path=out)
        fmt = format_from_path(out, fmt)
    sampler = PoseSampler(library, params, progress)
    for msg in sampler.notes:
        warnings.warn(msg, AssetkitWarning, stacklevel=2)
    with (
        TableWriter(out, sampler.schema(), fmt) as writer,
        progress.task("sample poses", total=params.n, unit="rows") as task,
    ):
        kc, dc = write_rows(sampler, params, writer, 0, params.n, task, client, out)
        per_class, per_dataset = counts_by_name(sampler, kc, dc)
        result = PoseSampleResult(
            path=out,
            rows=params.n,
            weight_summary=sampler.summary.to_dict(),
            class_counts_frames=sampler.classes.counts(),
            class_counts_samples=per_class,
            dataset_counts_samples=per_dataset,
            tpose_classes=sampler.classes.tpose_classes,
            refitted=sampler.refitted,
            warnings=sampler.notes,
        )
        writer.finish(pose_table_metadata(library.content_hash(), sampler, params, per_class, per_dataset))
    result.table = writer.table
    return result
