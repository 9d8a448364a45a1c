"""Identity rules: the fits in ``data/identity/`` load (known schema version, content hash)."""

from __future__ import annotations

from collections.abc import Iterator

from .context import QAContext
from .findings import Finding
from .rule import Rule, register


@register
class IdentityFitsRule(Rule):
    id = "identity.fits"
    description = (
        "identity fits in data/identity/ (when present) load: known schema version, content matches their fit_hash"
    )
    catalog = "identity"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..errors import AssetkitError
        from ..identity import store

        for path, load in (
            (store.body_path(ctx.library), store.load_body_fit),
            (store.face_path(ctx.library), store.load_face_fit),
        ):
            rel = path.relative_to(ctx.library.root).as_posix()
            if not path.exists():
                continue  # identity fits are optional: a library without them has nothing to check
            try:
                load(ctx.library)
            except AssetkitError as exc:
                yield self.failed(exc.message, path.stem, rel)


@register
class RecipesReadyRule(Rule):
    id = "identity.recipes-ready"
    description = (
        "render recipes can be made: the body-shape transfer and face-identity fits they draw identities from exist"
    )
    severity = "warning"
    catalog = "identity"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..identity import store

        for path, what, command in (
            (store.body_path(ctx.library), "body-shape transfer fit", "assetkit identity fit-body"),
            (store.face_path(ctx.library), "face-identity Gaussians", "assetkit identity fit-face"),
        ):
            if not path.exists():
                rel = path.relative_to(ctx.library.root).as_posix()
                yield self.failed(
                    f"render recipes cannot be made (`assetkit sample` needs identities): no {what}; run `{command}`",
                    path.stem,
                    rel,
                    check="recipes-ready",
                )
