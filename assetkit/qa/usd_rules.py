"""USD rules: every catalog layer through usd-core's ``pxr.UsdValidation`` validators and,
when installed, NVIDIA's ``usd_validation_nvidia``; each validator finding becomes a QA
finding whose ``check`` is the validator's rule name.

The root ``library.usda`` sublayers the domain layers, whose roots compose under its default
prim ``/Library`` (``/Library/Poses``, ...): every layer, the root included, is expected to
validate with zero errors and zero warnings, and every validator warning is reported.

Validation of large layers is slow (NVIDIA's engine takes ~10 s on a 2-million-frame pose
catalog), so:

- the layers are validated in worker processes, in parallel;
- ``library.usda`` is validated composed over *skeletons* of the domain layers (the same layer
  metadata and root prims, no children): the domain layers are validated in full on their own,
  and what only the root layer can get wrong — its metadata and how the domain roots compose —
  is the same on the skeletons, without validating every prim a second time;
- results are cached in ``data/qa/usd-cache.json`` keyed by the sha256 of the bytes validated
  (for the root layer: its own and the domain layers') and the validators' versions, since
  catalog layers change only when an ingest replaces them; whether each layer opens at all is
  in the check cache (:mod:`assetkit.qa.checkcache`) by its sha256 and usd-core's version.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .. import domains
from ..atomic import atomic_write_text
from ..schema import QA_USD_CACHE_VERSION
from . import paths as qa_paths
from .checkcache import check_identity, package_versions
from .context import QAContext
from .findings import CannotCheck, Finding
from .rule import Rule, register

VALIDATORS = ("usd", "nvidia")
FINDINGS_FORMAT = "2"  # 2: messages name the attributes the ASCII checker counts (cached results keyed by it)


def _catalog_domains() -> list[str]:
    return [d.name for d in domains.with_catalog()]


def _validate(path: str, validator: str) -> list[tuple]:
    """Worker: findings of one validator on one layer as plain tuples (picklable)."""
    from .. import usd

    if Path(path).name == "library.usda":
        with tempfile.TemporaryDirectory(prefix=".tmp-qa-") as tmp:
            root = _skeleton_library(Path(path), Path(tmp))
            found = usd.validate_usd(root, nvidia=False) if validator == "usd" else usd._validate_nvidia(root)
    elif validator == "usd":
        found = usd.validate_usd(path, nvidia=False)
    else:
        found = usd._validate_nvidia(path)
    out = []
    for f in found:
        message = f.message
        if f.rule == "UsdAsciiPerformanceChecker":
            message += _ascii_offenders(path)
        out.append((f.validator, f.rule, f.severity, message, _short_site(f.at)))
    return out


def _short_site(at: str) -> str:
    # NVIDIA's sites print as "PrimId(stage_id=..., path=/Poses)": keep the prim path.
    m = re.search(r"path=(/[^)\s,]*)", at or "")
    return m.group(1) if m else (at or "")


def site_text(at: str) -> str:
    """Where a validator finding is, naming the prim and, for a property path, the attribute."""
    if not at or not at.startswith("/"):
        return f" (at {at})" if at else " (the layer as a whole: no prim or attribute)"
    head, _, last = at.rpartition("/")
    if "." in last:
        prim, _, attr = last.partition(".")
        return f" (attribute {attr} of prim {head}/{prim})"
    return f" (prim {at})"


# NVIDIA's UsdAsciiPerformanceChecker names only the layer: list the attributes it counts.
_ASCII_ARRAY_LIMIT, _ASCII_SAMPLE_LIMIT, _ASCII_SHOWN = 64, 4, 5


def _ascii_offenders(path: str) -> str:
    """``": attribute a of prim /P (300 values), ..."`` for the arrays over 64 values and time
    sample sets over 4 in a layer, by the checker's own thresholds."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(path))
    if layer is None:
        return ""
    found: list[str] = []

    def visit(spec) -> None:
        for attr in spec.attributes:
            samples = layer.GetNumTimeSamplesForPath(attr.path)
            if samples > _ASCII_SAMPLE_LIMIT:
                found.append(f"attribute {attr.name} of prim {spec.path} ({samples} time samples)")
            elif attr.typeName.isArray and attr.HasDefaultValue() and attr.default is not None:
                try:
                    n = len(attr.default)
                except TypeError:
                    continue
                if n > _ASCII_ARRAY_LIMIT:
                    found.append(f"attribute {attr.name} of prim {spec.path} ({n} values)")
        for child in spec.nameChildren:
            visit(child)

    for prim in layer.rootPrims:
        visit(prim)
    if not found:
        return ""
    more = f" and {len(found) - _ASCII_SHOWN} more" if len(found) > _ASCII_SHOWN else ""
    return ": " + "; ".join(found[:_ASCII_SHOWN]) + more


def _skeleton_library(root_layer: Path, folder: Path) -> Path:
    """A copy of ``library.usda`` in ``folder`` over skeleton domain layers: each domain layer's
    layer metadata, root prims and their children (the domain roots under ``/Library``: type,
    specifier, kind, assetInfo), without anything deeper."""
    from pxr import Sdf

    shutil.copyfile(root_layer, folder / root_layer.name)
    for domain in _catalog_domains():
        src_path = root_layer.parent / f"{domain}.usda"
        if not src_path.is_file():
            continue
        src = Sdf.Layer.OpenAsAnonymous(str(src_path))
        dst = Sdf.Layer.CreateNew(str(folder / src_path.name))
        for key in src.pseudoRoot.ListInfoKeys():
            if key not in ("primChildren", "subLayers", "subLayerOffsets"):
                dst.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))

        def copy_head(prim, parent, depth: int) -> None:
            spec = Sdf.PrimSpec(parent, prim.name, prim.specifier, prim.typeName)
            for key in ("kind", "assetInfo", "documentation"):
                if prim.HasInfo(key):
                    spec.SetInfo(key, prim.GetInfo(key))
            if depth:
                for child in prim.nameChildren:
                    copy_head(child, spec, depth - 1)

        for prim in src.rootPrims:
            copy_head(prim, dst, 1)
        dst.Save()
    return folder / root_layer.name


def _cache_key(ctx: QAContext, rel: str, validator: str) -> str:
    from pxr import Usd

    from .. import usd
    from ..version import __version__

    parts = [
        rel,
        validator,
        __version__,
        FINDINGS_FORMAT,
        ".".join(map(str, Usd.GetVersion())),
        _nvidia_version() if validator == "nvidia" and usd.nvidia_available() else "",
    ]
    layers = [rel] + ([f"catalogs/{d}.usda" for d in _catalog_domains()] if rel.endswith("library.usda") else [])
    for layer in layers:
        parts.append(ctx.digest(layer))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


NVIDIA_VALIDATORS = "usd-validation-nvidia"  # its distribution (importlib.metadata normalises - and _)


def _nvidia_version() -> str:
    return package_versions(NVIDIA_VALIDATORS)[NVIDIA_VALIDATORS]


def _cache_file(ctx: QAContext) -> Path:
    return ctx.library.path(qa_paths.USD_CACHE)


def _load_cache(ctx: QAContext) -> dict:
    if not ctx.hashes.use_cache:
        return {}
    try:
        obj = json.loads(_cache_file(ctx).read_text())
    except (OSError, ValueError):
        return {}
    return obj.get("results", {}) if isinstance(obj, dict) and obj.get("version") == QA_USD_CACHE_VERSION else {}


def _save_cache(ctx: QAContext, cache: dict) -> None:
    if not ctx.hashes.use_cache:
        return
    try:
        atomic_write_text(
            _cache_file(ctx), json.dumps({"version": QA_USD_CACHE_VERSION, "results": cache}, sort_keys=True)
        )
    except OSError:
        pass  # read-only library: validated again next time


def _layers(ctx: QAContext) -> list[tuple[str, str]]:
    """(catalog name, path relative to the library root) of every layer present."""
    out = []
    for name, path in [("library", ctx.library.root_layer)] + [(d, ctx.library.catalog(d)) for d in _catalog_domains()]:
        if path.is_file():
            out.append((name, path.relative_to(ctx.library.root).as_posix()))
    return out


def _opens(ctx: QAContext, rel: str) -> bool:
    """Whether the layer (and, for the root layer, its sublayers) opens as USD."""
    opens = _layers_open(ctx)
    layers = [rel]
    if rel.endswith("library.usda"):
        layers += [
            ctx.library.catalog(d).relative_to(ctx.library.root).as_posix()
            for d in _catalog_domains()
            if ctx.library.catalog(d).is_file()
        ]
    return all(opens[r] for r in layers)


OPENS_CHECK = "usd.opens"  # whether a layer opens, in the check cache (opening poses.usda of 2M frames: 0.25 s)


def _layers_open(ctx: QAContext) -> dict[str, bool]:
    """Whether each layer present (:func:`_layers`) opens as USD, by path relative to the
    library root: worked out once per run, with one look-up in the check cache for all of them
    (a layer's result is kept while its sha256 and usd-core's version are unchanged)."""
    if "usd_opens" not in ctx.memo:
        from pxr import Sdf, Tf

        rels = [rel for _, rel in _layers(ctx)]
        todo, hits = ctx.checks.partition(
            OPENS_CHECK, rels, _opens_params, lambda r: {"layer": [r, ctx.digest(r)]}, _as_bool
        )
        opens = dict(hits)
        for rel, key in todo:
            try:
                opens[rel] = Sdf.Layer.OpenAsAnonymous(str(ctx.library.root / rel)) is not None
            except Tf.ErrorException:
                opens[rel] = False
            ctx.checks.store(OPENS_CHECK, key, opens[rel])
        ctx.memo["usd_opens"] = opens
    return ctx.memo["usd_opens"]


def _opens_params() -> dict:
    """This module's source and usd-core's version (part of each cached layer-opens key)."""
    return check_identity({}, [sys.modules[__name__]], ("usd-core",))


def _as_bool(raw: object) -> bool:
    if not isinstance(raw, bool):
        raise TypeError("a cached open result is true or false")
    return raw


def validation_results(ctx: QAContext, validators: tuple[str, ...]) -> dict[tuple[str, str], list[tuple] | str]:
    """``{(layer rel, validator): findings | error text}``, computed once per run for all
    requested validators (worker processes when there is more than one job)."""
    results = ctx.memo.setdefault("usd_results", {})
    jobs = [(rel, v) for _, rel in _layers(ctx) for v in validators if (rel, v) not in results]
    cache = _load_cache(ctx)
    keys = {job: _cache_key(ctx, *job) for job in jobs}
    for job in list(jobs):
        hit = cache.get(keys[job])
        if isinstance(hit, list):
            results[job] = [tuple(f) for f in hit]
            jobs.remove(job)
    if not jobs:
        return results
    # Largest layer first: it bounds the wall time.
    jobs.sort(key=lambda j: -(ctx.library.root / j[0]).stat().st_size)
    workers = min(len(jobs), os.cpu_count() or 1)
    with ctx.progress.task("validate USD", total=len(jobs), unit="layer") as task:
        if workers <= 1 or sum((ctx.library.root / j[0]).stat().st_size for j in jobs) < (1 << 20):
            for rel, v in jobs:
                results[(rel, v)] = _safe(str(ctx.library.root / rel), v)
                task.advance()
        else:
            import multiprocessing

            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(_safe, str(ctx.library.root / rel), v): (rel, v) for rel, v in jobs}
                for fut, key in futures.items():
                    results[key] = fut.result()
                    task.advance()
    for job in jobs:
        if isinstance(results[job], list):  # a crashed validator is retried next time
            cache[keys[job]] = [list(f) for f in results[job]]
    _save_cache(ctx, cache)
    return results


def _safe(path: str, validator: str) -> list[tuple] | str:
    try:
        return _validate(path, validator)
    except Exception as exc:  # a validator crashing on a layer is "could not check", with its text
        text = str(exc).strip().splitlines()
        return f"{type(exc).__name__}: {text[-1] if text else ''}"


class _ValidatorRule(Rule):
    validator = ""

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from .. import usd

        if self.validator == "nvidia" and not usd.nvidia_available():
            raise CannotCheck("usd_validation_nvidia is not installed (pip install usd-validation-nvidia)")
        # every selected validator in one pass over the layers (one pool of worker processes)
        wanted = tuple(r.validator for r in ctx.selected if isinstance(r, _ValidatorRule)) or (self.validator,)
        results = validation_results(ctx, wanted)
        for catalog, rel in _layers(ctx):
            found = results[(rel, self.validator)]
            if not _opens(ctx, rel):
                # Both validators then only say "it does not open": integrity.layers owns that failure.
                yield self.could_not_check(
                    "the layer does not open as USD (see integrity.layers)", catalog, rel, catalog=catalog
                )
                continue
            if isinstance(found, str):
                yield self.could_not_check(f"validator failed on this layer: {found}", catalog, rel, catalog=catalog)
                continue
            for _, rule, severity, message, at in found:
                text = message + site_text(at)
                if severity == "error":
                    yield self.failed(text, catalog, rel, check=rule, catalog=catalog)
                elif severity == "warning":
                    yield self.warning(text, catalog, rel, check=rule, catalog=catalog)
                # "info" findings are not problems and are left out


@register
class UsdCoreRule(_ValidatorRule):
    id = "usd.core"
    description = "every catalog layer passes usd-core's pxr.UsdValidation validators"
    validator = "usd"


@register
class UsdNvidiaRule(_ValidatorRule):
    id = "usd.nvidia"
    description = "every catalog layer passes NVIDIA's usd_validation_nvidia rules (when installed)"
    validator = "nvidia"
