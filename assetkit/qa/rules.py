"""The QA rule base class, the registry and rule selection.

Each rule is a small class with an ``id`` (``<group>.<name>``), a one-line ``description``,
the ``severity`` of what it finds and the ``catalog`` it reads; :meth:`Rule.check` yields
:class:`~assetkit.qa.findings.Finding` objects through the helpers :meth:`failed`,
:meth:`warning` and :meth:`could_not_check`. Rules register themselves with
:func:`register`, so ``assetkit qa --list-rules`` documents exactly what runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, ClassVar

from ..errors import BadArgument
from .findings import CATALOGS, SEVERITIES, Finding, Outcome

if TYPE_CHECKING:
    from .context import QAContext


class CannotCheck(Exception):
    """Raised inside a rule (or by the context it reads) when the rule cannot be evaluated."""

    def __init__(self, reason: str, asset: str = "", file: str = ""):
        super().__init__(reason)
        self.reason, self.asset, self.file = reason, asset, file


class Rule:
    """Base class of every QA rule. Subclasses set the class attributes and :meth:`check`."""

    id: ClassVar[str] = ""
    description: ClassVar[str] = ""
    severity: ClassVar[str] = "error"  # of what a failure means: "error" | "warning"
    catalog: ClassVar[str] = "library"

    def check(self, ctx: QAContext) -> Iterable[Finding]:  # pragma: no cover - abstract
        raise NotImplementedError

    # --- finding helpers -----------------------------------------------------------------
    def _finding(
        self, outcome: Outcome, severity: str, message: str, asset: str, file: str, check: str, catalog: str | None
    ) -> Finding:
        return Finding(catalog or self.catalog, self.id, asset, file, check, outcome.value, severity, message)

    def failed(
        self, message: str, asset: str = "", file: str = "", check: str = "", catalog: str | None = None
    ) -> Finding:
        """The asset breaks this rule (a rule of severity warning reports a warning instead)."""
        outcome = Outcome.FAILED if self.severity == "error" else Outcome.WARNING
        return self._finding(outcome, self.severity, message, asset, file, check, catalog)

    def warning(
        self, message: str, asset: str = "", file: str = "", check: str = "", catalog: str | None = None
    ) -> Finding:
        return self._finding(Outcome.WARNING, "warning", message, asset, file, check, catalog)

    def could_not_check(
        self, reason: str, asset: str = "", file: str = "", check: str = "", catalog: str | None = None
    ) -> Finding:
        return self._finding(Outcome.COULD_NOT_CHECK, self.severity, reason, asset, file, check, catalog)

    def run(self, ctx: QAContext) -> list[Finding]:
        """:meth:`check`, with library errors turned into one could-not-check finding."""
        from ..errors import AssetkitError

        try:
            return list(self.check(ctx))
        except CannotCheck as exc:
            return [self.could_not_check(exc.reason, exc.asset, exc.file)]
        except AssetkitError as exc:
            return [self.could_not_check(exc.message, exc.asset_id or "", _rel(ctx, exc.path))]
        except OSError as exc:
            return [self.could_not_check(f"{exc.strerror or exc}", "", _rel(ctx, exc.filename))]

    @classmethod
    def info(cls) -> dict:
        return {"id": cls.id, "description": cls.description, "severity": cls.severity, "catalog": cls.catalog}


def _rel(ctx: QAContext, path) -> str:
    if not path:
        return ""
    from pathlib import Path

    try:
        return Path(path).resolve().relative_to(ctx.library.root.resolve()).as_posix()
    except ValueError:
        return str(path)


_REGISTRY: dict[str, type[Rule]] = {}


def register(cls: type[Rule]) -> type[Rule]:
    """Class decorator: add a rule to the registry (ids are unique)."""
    if not cls.id or not cls.description:
        raise TypeError(f"{cls.__name__} needs an id and a description")
    if cls.severity not in SEVERITIES or cls.catalog not in CATALOGS:
        raise TypeError(f"{cls.__name__}: bad severity {cls.severity!r} or catalog {cls.catalog!r}")
    if cls.id in _REGISTRY and _REGISTRY[cls.id] is not cls:
        raise TypeError(f"duplicate rule id {cls.id!r}")
    _REGISTRY[cls.id] = cls
    return cls


def _load_rule_modules() -> None:
    # Import order is run order: integrity first, coverage last.
    from . import integrity, usd_rules, pose_rules, texture_rules, clothing_rules, environment_rules, coverage  # noqa: F401, I001


def all_rules() -> list[type[Rule]]:
    """Every registered rule, in run order (registration order: integrity first)."""
    _load_rule_modules()
    return list(_REGISTRY.values())


def _expand(items: Iterable[str], known: list[str]) -> set[str]:
    out: set[str] = set()
    for item in items:
        item = item.strip()
        if not item:
            continue
        # "poses" or "poses.*" selects a group; an exact id selects one rule.
        group = item.removesuffix(".*")
        hits = [r for r in known if r == item or r.startswith(group + ".")]
        if not hits:
            raise BadArgument(f"unknown QA rule {item!r}; see `assetkit qa --list-rules` (known: {', '.join(known)})")
        out.update(hits)
    return out


def select_rules(rules: Iterable[str] | None = None, skip: Iterable[str] | None = None) -> list[Rule]:
    """Instances of the rules to run: all, or those named in ``rules`` (ids or group prefixes
    like ``poses``), minus those in ``skip``. Unknown names raise :class:`BadArgument`."""
    classes = all_rules()
    known = [c.id for c in classes]
    chosen = _expand(rules, known) if rules else set(known)
    chosen -= _expand(skip or (), known)
    return [c() for c in classes if c.id in chosen]


def iter_rule_info() -> Iterator[dict]:
    for cls in all_rules():
        yield cls.info()


def rules_markdown() -> str:
    """The rules as a Markdown table (the README's QA table is this output)."""
    lines = ["| rule | severity | catalog | checks that |", "| --- | --- | --- | --- |"]
    lines += [f"| `{r['id']}` | {r['severity']} | {r['catalog']} | {r['description']} |" for r in iter_rule_info()]
    return "\n".join(lines) + "\n"
